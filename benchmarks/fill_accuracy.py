"""Accuracy of the paper's fill methods against per-coordinate interpolation on real recordings.

Follows ``BENCHMARK.md`` (two-sided mode): seeded gaps cut into observed data, filled, scored on
the deleted entries only. Uses the benchmark's own data loading and gap simulation
(:mod:`skelfix.bench.data`, :mod:`skelfix.bench.gaps`) so the figures match ``skelfix bench``.

Run::

    python benchmarks/fill_accuracy.py DATA_DIR [DATA_DIR ...] [--reps 10] [--methods ...]

Prints, per group, pattern and gap length, the mean MED (mm) per method, the best interpolation
(linear / pchip / spline), and the ratio of each bone-based method to it. A method may carry
parameters (``"dsra[choose='paper']"``); a trailing ``+c`` also runs the bone-length constraint
stage (:func:`skelfix.constrain.project_bone_lengths`) on its output, as ``skelfix.repair`` does.
"""

from __future__ import annotations

import argparse
import time as _time
import warnings
from collections import defaultdict

import numpy as np

from skelfix.bench.data import load
from skelfix.bench.gaps import simulate_cases
from skelfix.calibrate import bone_length_series
from skelfix.constrain import project_bone_lengths
from skelfix.filling import get_method

INTERP = ("linear", "pchip", "spline")


def _method(spec: str, params: dict[str, dict[str, object]]) -> object:
    """``name`` or ``name[key=value;...]`` (python literals), plus any ``--param name.key=value``."""
    import ast

    spec = spec.removesuffix("+c")
    name, _, rest = spec.partition("[")
    kw = dict(params.get(spec, params.get(name, {})))
    for item in filter(None, rest.rstrip("]").split(";")):
        k, v = item.split("=", 1)
        kw[k.strip()] = ast.literal_eval(v)
    return get_method(name, **kw)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gaps", type=int, nargs="+", default=[3, 6, 15, 30, 60])
    ap.add_argument("--patterns", nargs="+", default=["joint", "chain"])
    ap.add_argument("--methods", nargs="+", default=[*INTERP, "static", "dynamic", "dsra"])
    ap.add_argument("--param", action="append", default=[],
                    help="METHOD.NAME=VALUE (python literal) for a method parameter")
    args = ap.parse_args()
    params: dict[str, dict[str, object]] = defaultdict(dict)
    import ast
    for p in args.param:
        k, v = p.split("=", 1)
        m, n = k.split(".", 1)
        params[m][n] = ast.literal_eval(v)
    seqs, _ = load(args.data)
    byid = {s.id: s for s in seqs}
    cases = simulate_cases([(s.id, s.observed, s.truth.skeleton, s.fps) for s in seqs],
                           gap_frames=args.gaps, patterns=args.patterns, reps=args.reps,
                           seed=args.seed)
    with warnings.catch_warnings():  # bones never observed give NaN (All-NaN slice)
        warnings.simplefilter("ignore", RuntimeWarning)
        lengths = {s.id: np.nanmedian(bone_length_series(np.asarray(s.truth.positions),
                                                         s.truth.skeleton.parents), axis=0)
                   for s in seqs}
    med: dict[tuple, list[float]] = defaultdict(list)
    bone: dict[tuple, list[float]] = defaultdict(list)
    secs: dict[str, float] = defaultdict(float)
    for c in cases:
        s = byid[c.sequence]
        truth = np.asarray(s.truth.positions)
        pos = truth.copy()
        sl = slice(c.start, c.stop)
        fillable = c.deleted(pos.shape[0])
        pos[fillable] = np.nan
        for meth in args.methods:
            fm = _method(meth, params)
            t0 = _time.perf_counter()
            # only the case's own entries are filled (the recording's real gaps stay as they are)
            est = fm.fill_array(pos.copy(), s.truth.time, fillable=fillable, skeleton=s.truth.skeleton)
            secs[meth] += _time.perf_counter() - t0
            full = np.where(fillable[..., None], est, pos)
            if meth.endswith("+c"):  # then the bone-length constraint stage, as skelfix.repair does
                full = project_bone_lengths(full, fillable, s.truth.skeleton, lengths[s.id])
            got = full[sl][c.mask]
            err = np.linalg.norm(got - truth[sl][c.mask], axis=1) * 1000
            key = (s.group, c.pattern, c.gap_frames, meth)
            med[key].append(float(np.nanmean(err)) if np.isfinite(err).any() else np.nan)
            bl = bone_length_series(full[sl], s.truth.skeleton.parents)
            sk = s.truth.skeleton
            touch = c.mask.copy()
            for par, ch in sk.bones:  # (parent, child): bones from a deleted joint to its children
                touch[:, ch] |= c.mask[:, par]
            d = np.abs(bl - lengths[s.id][None, :])[touch & np.isfinite(bl)] * 1000
            if d.size:
                bone[key].append(float(d.mean()))
    groups = sorted({k[0] for k in med})
    print(f"cases={len(cases)} reps={args.reps} seed={args.seed}")
    for g in groups:
        for pat in args.patterns:
            rows = sorted({k[2] for k in med if k[0] == g and k[1] == pat})
            if not rows:
                continue
            print(f"\n[{g} / {pat}]  mean MED mm (n gaps); ratio = method / best interpolation")
            hdr = "gap " + "".join(f"{mm:>10}" for mm in args.methods) + "   best-int  " + \
                "  ".join(f"{mm}/bi" for mm in args.methods if mm not in INTERP)
            print(hdr)
            for gf in rows:
                vals = {mm: float(np.nanmean(med[(g, pat, gf, mm)])) for mm in args.methods}
                n = len(med[(g, pat, gf, args.methods[0])])
                ints = [mm for mm in args.methods if mm in INTERP]
                bi = min(ints, key=lambda mm: vals[mm]) if ints else None
                line = f"{gf:>3} " + "".join(f"{vals[mm]:>10.1f}" for mm in args.methods)
                if bi:
                    line += f"   {bi:>7}  " + "  ".join(
                        f"{vals[mm] / vals[bi]:>7.2f}" for mm in args.methods if mm not in INTERP)
                print(line + f"   (n={n})")
            be = {mm: float(np.nanmean(sum((bone[(g, pat, gf, mm)] for gf in rows), [])))
                  for mm in args.methods}
            print("bone-length err mm (mean over gaps): " +
                  ", ".join(f"{mm}={v:.2f}" for mm, v in be.items()))
    print("\nseconds per gap: " + ", ".join(f"{mm}={secs[mm] / max(1, len(cases)):.5f}"
                                             for mm in args.methods))


if __name__ == "__main__":
    main()
