#!/usr/bin/env python3
"""The retarget defaults by one stated rule (EVALUATION.md, "How the defaults
were chosen"), on the validation halves of the shared pairs:

  1. no honest measure worse than plain transfer on any half: the mean
     where the reference moves not at all (ratio <= 1), the relative L2
     error over all vertices not beyond that half's noise (ratio <= 1 + one
     standard error of the mean per-shape ratio), the drift of the still
     vertices not beyond 1.5 times;
  2. of the candidates that pass, the largest gain where the reference
     moves (the lowest mean ratio over the halves).

Halves: MakeHuman head -> ICT face with the issue's five examples and with
`keysmith suggest`'s five (scripts/fidelity_split.tsv), ICT identity 000 ->
MakeHuman head with its five (scripts/fidelity_split_ict_to_makehuman.tsv)
and the spike character (scripts/fidelity_split_spikes.tsv). The training
examples and the shapes mirroring makes are left out of every half. The test
halves are scored too, for the tables, but never read by the rule.

  python3 scripts/defaults_rule.py [--out DIR] [--half validation|test] [--only LABEL...]
      (needs a build; the characters from data/, or $KEYSMITH_DATA)
"""
import argparse
import json
import math
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
K = os.path.join(ROOT, "build", "tools", "keysmith")
D = os.environ.get("KEYSMITH_DATA", os.path.join(ROOT, "data"))

# label -> retarget options; plain transfer is the baseline of every ratio.
CANDIDATES = [
    ("amplitude (default)", []),
    ("mapping, pose-space 0.5", ["--correction", "mapping", "--pose-space", "0.5"]),
    ("mapping, pose-space 0", ["--correction", "mapping", "--pose-space", "0"]),
    ("mapping, 18 soft regions, pose-space 0.5", ["--correction", "mapping", "--regions", "auto", "--pose-space", "0.5"]),
    ("both, pose-space 0.5", ["--correction", "both", "--pose-space", "0.5"]),
    ("both, pose-space 0", ["--correction", "both", "--pose-space", "0"]),
]

def run(args, **kw):
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, **kw)


def split_half(path, half, column):
    names = []
    for line in open(os.path.join(ROOT, "scripts", path)):
        if line.startswith("#") or not line.strip():
            continue
        fields = line.rstrip("\n").split("\t")
        if fields[0] == half:
            names += fields[column].split("+")
    return names


def pairs_map(pairs):
    """source name -> its target shapes ("A+B" as both), from a pairs file (None: none)."""
    out = {}
    for line in open(pairs) if pairs else []:
        fields = line.rstrip("\n").split("\t")
        if not line.startswith("#") and len(fields) >= 2:
            out[fields[0]] = fields[1].split("+")
    return out


def target_names(pairs, source_names):
    if pairs is None:
        return list(source_names)
    mapped = pairs_map(pairs)
    return [t for name in source_names for t in mapped.get(name, [])]


class Half:
    """One character pair with one example set and its fixed split."""

    def __init__(self, label, source, target, markers, pairs, examples, split, split_column, out):
        self.label, self.source, self.target = label, source, target
        self.markers, self.pairs, self.examples = markers, pairs, examples
        self.split, self.split_column, self.out = split, split_column, out
        self.extra = ["--keep-rest", "0.01"] if pairs is None else []
        self.corr = os.path.join(out, label.split("/")[0] + ".corr")

    def common(self):
        args = ["--source", self.source, "--target", self.target, "--markers", self.markers,
                "--correspondence", self.corr, "--backend", "cpu", "--quiet"] + self.extra
        return args + (["--pairs", self.pairs] if self.pairs else [])

    def result(self, tag, options):
        path = os.path.join(self.out, f"{self.label.replace('/', '-')}-{tag}.glb")
        if options is None:
            run([K, "transfer"] + self.common() + ["--out", path])
        else:
            report = path[:-4] + ".json"
            run([K, "retarget"] + self.common() + ["--examples", ",".join(self.examples)] + options
                + ["--out", path, "--report", report])
            mirrored = [m["example"] for m in json.load(open(report)).get("mirror", {}).get("examples", [])]
            self.mirrored = sorted(set(getattr(self, "mirrored", [])) | set(mirrored))
        return path

    def score(self, path, half):
        """The evaluate report's result over a half (None: every held-out shape)."""
        exclude = target_names(self.pairs, self.examples)
        if half is not None:
            other = "test" if half == "validation" else "validation"
            exclude += getattr(self, "mirrored", []) + split_half(self.split, other, self.split_column)
        report = path[:-4] + f"-{half or 'all'}.json"
        args = [K, "evaluate", "--result", path, "--reference", self.target, "--exclude", ",".join(exclude),
                "--report", report] + (["--pairs", self.pairs] if self.pairs else [])
        run(args, stderr=subprocess.DEVNULL)
        return json.load(open(report))["result"]


def measures(result):
    shapes = [s for s in result["shapes"] if not s.get("combination")]
    return {
        "n": len(shapes),
        "ref": result["mean_of_reference_moving_means_percent"],
        "rel": result["pooled_relative_l2_percent"],
        "drift": result["mean_drift_percent"],
        "moving": result["mean_of_means_percent"],
        "worst": result["worst_vertex_percent"],
        "scale": result["mean_best_scale"],
        "per_shape": {s["name"]: (s["reference_moving_mean_percent"], s["relative_l2_percent"]) for s in shapes},
    }


def ratio_noise(mine, base, index):
    """Mean and standard error of the per-shape ratios of one measure."""
    r = [mine["per_shape"][n][index] / b[index] for n, b in base["per_shape"].items() if b[index] > 0]
    mean = sum(r) / len(r)
    sd = math.sqrt(sum((x - mean) ** 2 for x in r) / max(1, len(r) - 1))
    return sd / math.sqrt(len(r)), sum(1 for x in r if x > 1.10)


def halves(out):
    mh, ict_face = f"{D}/makehuman/makehuman_head.glb", f"{D}/ict/ict_face.glb"
    pairs = f"{D}/pairs_makehuman_head_to_ict.tsv"
    markers = f"{D}/markers_makehuman_head_to_ict_face.txt"
    # ICT -> MakeHuman: the shared head markers with their columns swapped and
    # the pairs file reversed without its A+B entries (as scripts/fidelity.sh).
    rev_markers, rev_pairs = os.path.join(out, "markers_ict_to_mh.txt"), os.path.join(out, "pairs_ict_to_mh.tsv")
    with open(rev_markers, "w") as f:
        for line in open(f"{D}/markers_makehuman_head_to_ict.txt"):
            w = line.split()
            if not line.startswith("#") and len(w) >= 2:
                f.write(" ".join([w[1], w[0]] + w[2:]) + "\n")
    with open(rev_pairs, "w") as f:
        for line in open(pairs):
            w = line.rstrip("\n").split("\t")
            if not line.startswith("#") and len(w) == 2 and "+" not in w[1]:
                f.write(f"{w[1]}\t{w[0]}\n")
    return [
        Half("mh-ict_face/issue", mh, ict_face, markers, pairs,
             "jawOpen,eyeBlinkLeft,mouthSmileLeft,mouthPucker,browInnerUp".split(","), "fidelity_split.tsv", 2, out),
        Half("mh-ict_face/suggest", mh, ict_face, markers, pairs,
             "mouthLeft,jawOpen,jawLeft,mouthSmileLeft,noseSneerRight".split(","), "fidelity_split.tsv", 2, out),
        Half("ict-mh/issue", f"{D}/ict/ict_identity000.glb", mh, rev_markers, rev_pairs,
             "jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browDown_L".split(","),
             "fidelity_split_ict_to_makehuman.tsv", 2, out),
        Half("spikes/issue", ict_face, f"{D}/ict/ict.glb", os.path.join(ROOT, "scripts", "markers_ict_face_to_head.txt"),
             None, "jawOpen,eyeBlink_L,mouthSmile_L,mouthPucker,browInnerUp_L".split(","),
             "fidelity_split_spikes.tsv", 1, out),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "defaults_rule"))
    ap.add_argument("--half", default="validation", choices=["validation", "test", "all"])
    ap.add_argument("--only", nargs="*", help="candidate labels to run (default: all)")
    ap.add_argument("--extra", action="append", default=[],
                    help="one more candidate: LABEL=OPTION,OPTION,... (retarget options)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    candidates = [c for c in CANDIDATES if not a.only or c[0] in a.only]
    for e in a.extra:
        label, _, opts = e.partition("=")
        candidates.append((label, opts.split(",") if opts else []))
    half = None if a.half == "all" else a.half
    rows = {}
    hs = halves(a.out)
    for h in hs:
        results = {}
        for i, (label, options) in enumerate(candidates):
            results[label] = h.result(f"c{i}", options)
        base = measures(h.score(h.result("transfer", None), half))
        print(f"# {h.label}: {a.half} half, {base['n']} shapes; plain transfer: where the reference moves "
              f"{base['ref']:.4f}%, relative L2 {base['rel']:.2f}%, drift {base['drift']:.4f}%, "
              f"worst {base['worst']:.2f}%, scale {base['scale']:.3f}", flush=True)
        for label, path in results.items():
            m = measures(h.score(path, half))
            se_ref, worse_ref = ratio_noise(m, base, 0)
            se_rel, worse_rel = ratio_noise(m, base, 1)
            row = {"ref": m["ref"] / base["ref"], "rel": m["rel"] / base["rel"], "drift": m["drift"] / base["drift"],
                   "se_ref": se_ref, "se_rel": se_rel, "worse": max(worse_ref, worse_rel),
                   "moving": m["moving"] / base["moving"], "worst": m["worst"], "scale": m["scale"]}
            row["pass"] = row["ref"] <= 1.0 and row["rel"] <= 1 + se_rel and row["drift"] <= 1.5
            rows.setdefault(label, {})[h.label] = row
            print(f"  {label:40s} ref {row['ref']:.3f}x (se {se_ref:.3f})  rel. L2 {row['rel']:.3f}x (se {se_rel:.3f})"
                  f"  drift {row['drift']:.2f}x  moving {row['moving']:.3f}x  worst {m['worst']:.2f}%"
                  f"  scale {m['scale']:.3f}  >10% worse {row['worse']:2d}  {'pass' if row['pass'] else 'FAIL'}",
                  flush=True)
    print(f"# the rule on the {a.half} halves: passes every half, then the lowest mean ratio where the reference moves")
    ranked = []
    for label, per in rows.items():
        mean_ref = sum(r["ref"] for r in per.values()) / len(per)
        ok = all(r["pass"] for r in per.values())
        ranked.append((not ok, mean_ref, label))
        print(f"  {label:40s} mean ratio where the reference moves {mean_ref:.3f}  {'passes' if ok else 'fails'}")
    ranked.sort()
    if ranked and not ranked[0][0]:
        print(f"chosen: {ranked[0][2]}")
    else:
        print("chosen: none passes; plain transfer stands")


if __name__ == "__main__":
    sys.exit(main())
