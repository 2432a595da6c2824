#!/usr/bin/env python3
"""Variants of the amplitude prior (docs/method.md, "Amplitude"), scored on the
validation halves of scripts/defaults_rule.py, for EVALUATION.md ("How the
defaults were chosen"). Each variant scales plain transfer's displacements
by a per-vertex alpha made from the examples' num_v = sum <a, s> and
den_v = sum |s|^2 (k = mean den):

  global             alpha = the examples' one least-squares scale
  to global          alpha_v = (num_v + k global) / (den_v + k)
  to one             alpha_v = (num_v + k) / (den_v + k)
  neighbourhood      alpha_v = (num_v + k beta_v) / (den_v + k), beta_v = (N_v + k2) / (D_v + k2),
                     N, D Gaussian sums (sigma 0.1 diagonal) over sampled vertices (the shipped
                     model diffuses them over the surface instead: keysmith retarget itself)

and four that go past one scale per vertex:

  normal / tangent   two scales per vertex, one for the motion along the vertex normal
                     and one across it, each as "neighbourhood"

  span (3x3 map)     per vertex the 3x3 map L = (sum a s^T + k/3 global I)(sum s s^T + k/3 I)^-1
                     (the examples' motion as a linear map of the transfer's, limited to
                     the directions they span, shrunk toward global I)

  per-shape weights  each shape's num and den weighted by its region weights (the
                     examples it resembles count more; the default's report), then as
                     "neighbourhood" with the shipped prior
  gated mappings     the default plus the mappings' correction (c1: --correction
                     mapping), each vertex's share g = |d|^2 / (|d|^2 + (0.002 diagonal)^2)
                     of it, d the vertex's transferred displacement, so that no
                     correction reaches a vertex the shape does not move

in numpy, through the keysmith Python module, on the transfers that
defaults_rule.py saved. Run defaults_rule.py first (its --out folder):

  PYTHONPATH=build/python /usr/bin/python3 scripts/amplitude_variants.py [--out out/defaults_rule] [--half validation]
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import defaults_rule as dr  # noqa: E402
import keysmith as ks  # noqa: E402


def neighbourhood(X, num, den, sigma):
    samples = np.arange(0, len(X), max(1, len(X) // 1500))
    N, D = np.zeros(len(X)), np.zeros(len(X))
    for c in range(0, len(X), 2000):
        d2 = ((X[c:c + 2000, None, :] - X[None, samples, :]) ** 2).sum(-1)
        g = np.exp(-d2 / (2 * sigma ** 2)) * (d2 <= 9 * sigma ** 2)
        N[c:c + 2000], D[c:c + 2000] = g @ num[samples], g @ den[samples]
    return N, D


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(dr.ROOT, "out", "defaults_rule"))
    ap.add_argument("--half", default="validation", choices=["validation", "test", "all"])
    a = ap.parse_args()
    half = None if a.half == "all" else a.half
    for h in dr.halves(a.out):
        tag = h.label.replace("/", "-")
        report = json.load(open(os.path.join(a.out, f"{tag}-c0.json")))
        h.mirrored = [m["example"] for m in report.get("mirror", {}).get("examples", [])]
        transfer, artist = ks.load(os.path.join(a.out, f"{tag}-transfer.glb")), ks.load(h.target)
        default = ks.load(os.path.join(a.out, f"{tag}-c0.glb"))
        pm, by_name = dr.pairs_map(h.pairs), {n: i for i, n in enumerate(artist.names)}
        names, D = list(transfer.names), np.array(transfer.deltas)

        def artist_of(n):
            return artist.deltas[by_name[n]] if n in by_name else sum(artist.deltas[by_name[p]] for p in pm[n])

        examples = []
        for e in h.examples:
            t = pm.get(e, [e]) if h.pairs else [e]
            examples.append(e if e in names else (t[0] if len(t) == 1 else e))
        ex = [names.index(e) for e in examples]
        S, A = D[ex], np.array([artist_of(e) for e in examples])
        base = dr.measures(ks.evaluate(transfer, h.target, pairs=h.pairs or "", exclude=exclusions(h, half))["result"])
        num, den = (S * A).sum(axis=(0, 2)), (S * S).sum(axis=(0, 2))
        k, glob = den.mean(), (S * A).sum() / (S * S).sum()
        X = np.array(transfer.vertices)
        diagonal = np.linalg.norm(X.max(0) - X.min(0))
        beta = neighbourhood_prior(X, num, den, diagonal)
        alpha_default = recovered_scale(D, np.array(default.deltas), names, ex + [names.index(n) for n in h.mirrored
                                                                                  if n in names])
        variants = {
            f"global ({glob:.3f})": np.full(len(num), glob),
            "to global": (num + k * glob) / (den + k),
            "to one": (num + k) / (den + k),
            "neighbourhood": (num + k * beta) / (den + k),
        }
        weights = {s["name"]: np.array(s["region_weights"][0][:len(ex)]) for s in report["shapes"]
                   if "region_weights" in s}
        mapping = ks.load(os.path.join(a.out, f"{tag}-c1.glb"))

        def per_shape(i):  # the examples weighted by the shape's region weights
            w = weights.get(names[i])
            if w is None or w.sum() <= 0:
                return np.clip(variants["neighbourhood"], 0, 3)[:, None] * D[i]
            w = w / w.sum() * len(w)
            nx, dx = (w[:, None] * (S * A).sum(2)).sum(0), (w[:, None] * (S * S).sum(2)).sum(0)
            return np.clip((nx + k * beta) / (dx + k), 0, 3)[:, None] * D[i]

        def gated(i):  # the default plus the mappings' correction where the shape moves
            d2 = (D[i] ** 2).sum(1)
            g = d2 / (d2 + (0.002 * diagonal) ** 2)
            return alpha_default[:, None] * D[i] + g[:, None] * (np.array(mapping.deltas[i]) - D[i])

        print(f"# {h.label}, {a.half} half, {base['n']} shapes: ratios to plain transfer")
        mirrored = {n: default.deltas[list(default.names).index(n)] for n in h.mirrored if n in default.names}
        makers = {label: (lambda i, al=al: np.clip(al, 0, 3)[:, None] * D[i]) for label, al in variants.items()}
        SA, SS = np.einsum("mvi,mvj->vij", A, S), np.einsum("mvi,mvj->vij", S, S)
        L = (SA + k / 3 * glob * np.eye(3)) @ np.linalg.inv(SS + k / 3 * np.eye(3))
        makers["span (3x3 map)"] = lambda i: np.einsum("vij,vj->vi", L, D[i])
        normal = vertex_normals(X, np.array(transfer.triangles))
        sn, an = (S * normal).sum(2), (A * normal).sum(2)
        St, At = S - sn[..., None] * normal, A - an[..., None] * normal
        a_n = shrunk(X, (sn * an).sum(0), (sn ** 2).sum(0), diagonal)
        a_t = shrunk(X, (St * At).sum((0, 2)), (St ** 2).sum((0, 2)), diagonal)

        def normal_tangent(i):
            dn = (D[i] * normal).sum(1, keepdims=True)
            return a_n[:, None] * dn * normal + a_t[:, None] * (D[i] - dn * normal)

        makers["normal / tangent"] = normal_tangent
        makers["per-shape weights"] = per_shape
        makers["gated mappings"] = gated
        for label, make in makers.items():
            scaled = np.array([make(i) for i in range(len(names))])
            for i in ex:
                scaled[i] = artist_of(names[i])
            for n, d in mirrored.items():
                scaled[names.index(n)] = d
            shapes = ks.Blendshapes(transfer.vertices, transfer.triangles, names, scaled)
            m = dr.measures(ks.evaluate(shapes, h.target, pairs=h.pairs or "", exclude=exclusions(h, half))["result"])
            worse = sum(1 for n, b in base["per_shape"].items()
                        if m["per_shape"][n][0] > 1.1 * b[0] or m["per_shape"][n][1] > 1.1 * b[1])
            print(f"  {label:18s} where the reference moves {m['ref'] / base['ref']:.3f}x  relative L2 "
                  f"{m['rel'] / base['rel']:.3f}x  drift {m['drift'] / base['drift']:.2f}x  >10% worse {worse}")


def vertex_normals(V, F):
    n = np.zeros_like(V)
    face = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    for c in range(3):
        np.add.at(n, F[:, c], face)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)


def shrunk(X, num, den, diagonal):
    """num / den shrunk toward the neighbourhood's scale, and that toward 1 ("neighbourhood")."""
    k = den.mean()
    return np.clip((num + k * neighbourhood_prior(X, num, den, diagonal)) / (den + k), 0, 3)


def neighbourhood_prior(X, num, den, diagonal):
    """beta: the neighbourhood's scale (Gaussian sums, sigma 0.1 diagonal) shrunk toward 1."""
    N, D = neighbourhood(X, num, den, 0.1 * diagonal)
    return (N + D.mean()) / (D + D.mean())


def recovered_scale(D, scaled, names, skip):
    """The default's per-vertex scale, read back from its results (scaled = alpha D)."""
    keep = [i for i in range(len(names)) if i not in set(skip)]
    num = sum((scaled[i] * D[i]).sum(1) for i in keep)
    den = sum((D[i] ** 2).sum(1) for i in keep)
    return np.where(den > 0, num / np.maximum(den, 1e-300), 1.0)


def exclusions(h, half):
    exclude = dr.target_names(h.pairs, h.examples)
    if half is not None:
        other = "test" if half == "validation" else "validation"
        exclude += h.mirrored + dr.split_half(h.split, other, h.split_column)
    return exclude


if __name__ == "__main__":
    sys.exit(main())
