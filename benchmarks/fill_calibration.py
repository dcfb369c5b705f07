"""How honest is the repair report's ``expected_error_mm``? Expected against actual on bench gaps.

Cuts the benchmark's seeded gaps (``BENCHMARK.md``, two-sided mode, via :mod:`skelfix.bench`) into
the shared recordings, fills them with the method, and for every filled run (one joint, one gap)
compares the actual mean 3-D error with the expected error :func:`skelfix.pipeline.expected_errors`
computes from pseudo-gaps beside it (what ``skelfix repair`` puts in its report).

Run::

    python benchmarks/fill_calibration.py DATA_DIR [DATA_DIR ...] [--reps 3] [--method dsra] \
        [--constrain] [--groups azure kinect_v1]

With ``--constrain`` the fill and the estimate both go through the constraint as in
:func:`skelfix.repair`: the calibrated lengths and the length statistics measured once on the
real fill and passed to the pseudo-gap pass.

Prints, per group and gap length: runs, median actual/expected ratio, share of runs with actual
< 2x expected, Spearman correlation of expected and actual, and the share of runs that got an
expected error (an expected error of 0 counts as one: right where the actual error is under
0.005 mm too, infinitely optimistic elsewhere). ``--json`` writes one record per run: expected,
actual, the pseudo-gaps it was measured on and the difficulty measures.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict

import numpy as np
from scipy.stats import spearmanr

from skelfix import Motion
from skelfix.bench.data import load
from skelfix.bench.gaps import simulate_cases
from skelfix.constrain import bone_lengths, length_stats, unfilled_lengths
from skelfix.expected_error import combine_parts, expected_error_parts
from skelfix.filling import get_method
from skelfix.flags import runs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gaps", type=int, nargs="+", default=[3, 6, 15, 30, 60])
    ap.add_argument("--patterns", nargs="+", default=["joint", "chain"])
    ap.add_argument("--method", default="dsra")
    ap.add_argument("--method-param", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter of the method (an int, float or string), e.g. pseudo_rings=2")
    ap.add_argument("--constrain", action="store_true",
                    help="score and predict after the bone-length constraint (as skelfix.repair)")
    ap.add_argument("--groups", nargs="+", default=None, help="only these groups")
    ap.add_argument("--per-side", type=int, default=None,
                    help="pseudo-gaps on each side of a gap (expected_errors' per_side; default "
                         "as skelfix.repair)")
    ap.add_argument("--json", default=None,
                    help="write one record per filled run (expected, actual, its pseudo-gaps) here")
    args = ap.parse_args()
    fm = get_method(args.method, **dict(_param(p) for p in args.method_param))
    seqs, _ = load(args.data)
    if args.groups:
        seqs = [s for s in seqs if s.group in args.groups]
    byid = {s.id: s for s in seqs}
    cases = simulate_cases([(s.id, s.observed, s.truth.skeleton, s.fps) for s in seqs],
                           gap_frames=args.gaps, patterns=args.patterns, reps=args.reps,
                           seed=args.seed)
    pairs: dict[tuple[str, int], list[tuple[float, float]]] = defaultdict(list)
    missing: dict[tuple[str, int], int] = defaultdict(int)
    records: list[dict[str, object]] = []
    t0 = time.process_time()
    for c in cases:
        s = byid[c.sequence]
        truth = np.asarray(s.truth.positions)
        pos = truth.copy()
        fillable = c.deleted(pos.shape[0])
        pos[fillable] = np.nan
        m = Motion(positions=pos, time=s.truth.time, skeleton=s.truth.skeleton)
        est = fm.fill_array(pos.copy(), s.truth.time, fillable=fillable, skeleton=s.truth.skeleton)
        wrote = fillable & np.isfinite(est).all(axis=2)
        lengths = stats = None
        if args.constrain:
            f = m.replace(positions=np.where(wrote[..., None], est, pos), filled=wrote, op="fill",
                          params={})
            lengths = unfilled_lengths(f)
            stats = length_stats(f.positions, wrote, f.skeleton, lengths, f.time)
            est = np.asarray(bone_lengths(f, lengths=lengths, stats=stats).positions)
        parts = expected_error_parts(m, wrote, fm, constrain=args.constrain, lengths=lengths,
                                     stats=stats, per_side=args.per_side)
        exp = {(e["joint"], e["start"]): e for e in combine_parts(parts)}
        part = {(p["joint"], p["start"]): p for p in parts}
        key = (s.group, c.gap_frames)
        for j in range(pos.shape[1]):
            for a, b in runs(wrote[:, j]):
                act = 1000 * float(np.linalg.norm(est[a:b, j] - truth[a:b, j], axis=1).mean())
                e = exp[(j, a)]["expected_error_mm"]
                if args.json:
                    records.append({"group": s.group, "sequence": c.sequence, "pattern": c.pattern,
                                    "gap": c.gap_frames, "rep": c.rep, "joint": j, "start": a,
                                    "stop": b, "actual_mm": act, "expected_mm": e,
                                    "from": exp[(j, a)]["expected_error_from"],
                                    "pseudo": part[(j, a)]["pseudo"],
                                    "similar": part[(j, a)]["similar"],
                                    "measures": part[(j, a)].get("measures")})
                if e is None:
                    missing[key] += 1
                else:
                    pairs[key].append((e, act))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"method": args.method, "seed": args.seed, "constrain": args.constrain,
                       "records": records}, fh)
    print(f"method={args.method} {' '.join(args.method_param)} constrain={args.constrain} "
          f"cases={len(cases)} reps={args.reps} seed={args.seed} cpu={time.process_time() - t0:.0f}s")
    print(f"{'group':<8}{'gap':>4}{'runs':>6}{'exp mm':>8}{'act mm':>8}{'med act/exp':>12}"
          f"{'act<2exp':>10}{'spearman':>10}{'with exp':>10}")
    allp: dict[str, list[tuple[float, float]]] = defaultdict(list)
    miss_g: dict[str, int] = defaultdict(int)
    for (g, gf) in sorted(pairs):
        p = np.array(pairs[(g, gf)])
        allp[g] += pairs[(g, gf)]
        miss_g[g] += missing[(g, gf)]
        r = _ratios(p)
        rho = spearmanr(p[:, 0], p[:, 1]).statistic if len(p) > 2 else float("nan")
        share = len(p) / (len(p) + missing[(g, gf)])
        print(f"{g:<8}{gf:>4}{len(p):>6}{np.mean(p[:, 0]):>8.1f}{np.mean(p[:, 1]):>8.1f}"
              f"{np.median(r):>12.2f}{np.mean(r < 2):>10.2f}{rho:>10.2f}{share:>10.2f}")
    for g, lst in sorted(allp.items()):
        p = np.array(lst)
        r = _ratios(p)
        print(f"{g:<8}{'all':>4}{len(p):>6}{np.mean(p[:, 0]):>8.1f}{np.mean(p[:, 1]):>8.1f}"
              f"{np.median(r):>12.3f}{np.mean(r < 2):>10.3f}"
              f"{spearmanr(p[:, 0], p[:, 1]).statistic:>10.3f}{len(p) / (len(p) + miss_g[g]):>10.3f}")


def _param(text: str) -> tuple[str, object]:
    name, _, value = text.partition("=")
    for kind in (int, float):
        try:
            return name, kind(value)
        except ValueError:
            pass
    return name, value


def _ratios(p: np.ndarray) -> np.ndarray:
    """actual / expected per run; an expected error of 0 (under the report's 0.01 mm) is right
    (ratio 1) where the actual error is under 0.005 mm too, infinitely optimistic elsewhere."""
    exp, act = p[:, 0], p[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(exp > 0, act / np.where(exp > 0, exp, 1.0), np.where(act < 0.005, 1.0, np.inf))


if __name__ == "__main__":
    main()
