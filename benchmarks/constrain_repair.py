"""Does the constraint undo the fill? ``skelfix.repair`` with and without ``constrain``, as a user runs it.

On every Azure Kinect take found under the data folders, hides observed stretches of six limb joints
(elbows, wrists, knees; lengths 4, 8, 15 and 25 frames, ``--reps`` stretches per joint and length,
seeded, each with two observed frames on both sides and apart from the others), runs
:func:`skelfix.repair` on the take as a user would (default method and reasons; the take's own
low-confidence samples are masked and filled too), and scores only the hidden stretches against the
values the tracker had there.

Run::

    python benchmarks/constrain_repair.py DATA_DIR [DATA_DIR ...] [--seed 0] [--reps 3]

Prints per gap length and setting (``constrain=True`` / ``False``): spans, median and mean error
(mm), median actual/expected error, share of spans under 2x the expected error, Spearman rank
correlation of expected and actual, mean bone error (mm) in the hidden frames against the interval
the constraint stage aims at (:func:`skelfix.constrain.length_targets`, 0 inside it), and the
velocity step at the span edges (mean over edges of the change of velocity across the edge, mm/s),
output against the truth's. Then per span (the same spans with and without the constraint): the
share of spans whose largest edge step exceeds the truth's, with and without the constraint, what
the constraint adds to a span's largest edge step (median, 95th percentile, largest; mm/s), and the
share of spans whose constrained step exceeds both the truth's and the unconstrained fill's (the
steps the constraint is to blame for), at all and by more than 100 mm/s, with the largest excess.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

import skelfix
from skelfix.constrain import length_targets, unfilled_lengths
from skelfix.motion import observed_mask

JOINTS = ("ELBOW_LEFT", "WRIST_LEFT", "ELBOW_RIGHT", "WRIST_RIGHT", "KNEE_LEFT", "KNEE_RIGHT")
LENGTHS = (4, 8, 15, 25)


def _takes(dirs: list[str]) -> list[skelfix.Motion]:
    out = []
    for d in dirs:
        for f in sorted(Path(d).rglob("*")):
            if not f.is_file() or f.suffix not in (".gz", ".csv", ".json"):
                continue
            try:
                got = skelfix.read(f)
            except skelfix.SkelfixError:
                continue
            for m in got if isinstance(got, list) else [got]:
                if m.skeleton.name == "azure_kinect":
                    out.append(m)
    return out


def _hide(obs: np.ndarray, joints: list[int], m: int, reps: int,
          rng: np.random.Generator) -> np.ndarray:
    n = obs.shape[0]
    hide = np.zeros_like(obs)
    for j in joints:
        taken = np.zeros(n, dtype=bool)
        for _ in range(reps):
            for _try in range(200):
                a = int(rng.integers(3, n - m - 3))
                lo, hi = a - 3, a + m + 3
                if obs[lo:hi, j].all() and not taken[lo - m:hi + m].any():
                    hide[a:a + m, j] = True
                    taken[a:a + m] = True
                    break
    return hide


def _edge_steps(x: np.ndarray, t: np.ndarray, j: int, a: int, b: int) -> list[float]:
    out = []
    for e in (a, b):   # velocity change across the edge frames e-1 | e
        if e - 2 < 0 or e + 1 > x.shape[0] - 1:
            continue
        seg = x[e - 2:e + 1, j]
        v = np.diff(seg, axis=0) / np.diff(t[e - 2:e + 1])[:, None]
        out.append(float(np.linalg.norm(v[1] - v[0]) * 1000.0))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--method", default=None, help="fill method (default: repair's default)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    takes = _takes(args.data)
    rows: dict[tuple[int, bool], dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    n_spans = 0
    for take in takes:
        obs = observed_mask(take)
        js = [take.joints.index(n) for n in JOINTS]
        truth = np.asarray(take.positions)
        parents = take.skeleton.parents
        for m in LENGTHS:
            hide = _hide(obs, js, m, args.reps, rng)
            pos = np.where(hide[..., None], np.nan, truth)
            inp = take.replace(positions=pos)
            for constrain in (True, False):
                kw = {} if args.method is None else {"method": args.method}
                out, rep = skelfix.repair(inp, constrain=constrain, **kw)
                exp = {(s["joint"], s["start"]): s.get("expected_error_mm") for s in rep.filled}
                x = np.asarray(out.positions)
                r = rows[(m, constrain)]
                goal, band = length_targets(x, np.asarray(out.filled), take.skeleton,
                                            unfilled_lengths(out), take.time)
                for j in js:
                    for a, b in skelfix.flags.runs(hide[:, j]):
                        if constrain:
                            n_spans += 1
                        act = float(np.linalg.norm(x[a:b, j] - truth[a:b, j], axis=1).mean()) * 1e3
                        r["act"].append(act)
                        e = exp.get((take.joints[j], a))
                        r["exp"].append(np.nan if e is None else float(e))
                        so = _edge_steps(x, take.time, j, a, b)
                        st = _edge_steps(truth, take.time, j, a, b)
                        r["step_out"] += so
                        r["step_truth"] += st
                        r["span_step"].append(max(so, default=np.nan))
                        r["span_step_truth"].append(max(st, default=np.nan))
                        r["span_id"].append(f"{Path(take.meta.get('source', '?')).name}:"
                                            f"{take.joints[j]}:{a}-{b}")
                        # the bone to the parent and to every child: how far its length lies
                        # outside the interval the constraint stage aims at (0 inside)
                        for c, p in [(j, parents[j])] + [(k, j) for k in take.skeleton.children[j]]:
                            ln = np.linalg.norm(x[a:b, c] - x[a:b, p], axis=1)
                            dev = np.clip(np.abs(ln - goal[a:b, c]) - band[a:b, c], 0, None)
                            r["bone_dev"] += (dev[np.isfinite(dev)] * 1e3).tolist()
    print(f"takes={len(takes)} spans={n_spans} seed={args.seed} reps={args.reps} "
          f"method={args.method or 'default'}")
    print(f"{'gap':>4}{'constrain':>10}{'spans':>6}{'median':>8}{'mean':>8}{'act/exp':>8}"
          f"{'<2exp':>7}{'rho':>6}{'bone_err':>10}{'vstep':>8}{'vstep_truth':>12}")
    for constrain in (True, False):
        pa, pe = [], []
        for m in LENGTHS:
            r = rows[(m, constrain)]
            act, exp = np.array(r["act"]), np.array(r["exp"])
            ok = np.isfinite(exp) & (exp > 0)
            pa += act[ok].tolist()
            pe += exp[ok].tolist()
            ratio = act[ok] / exp[ok]
            rho = spearmanr(exp[ok], act[ok]).statistic
            print(f"{m:>4}{constrain!s:>10}{act.size:>6}{np.median(act):>8.1f}{act.mean():>8.1f}"
                  f"{np.median(ratio):>8.2f}{np.mean(ratio < 2):>7.2f}{rho:>6.2f}"
                  f"{np.mean(r['bone_dev']):>10.2f}{np.mean(r['step_out']):>8.0f}"
                  f"{np.mean(r['step_truth']):>12.0f}")
        a_, e_ = np.array(pa), np.array(pe)
        print(f"{'all':>4}{constrain!s:>10}{a_.size:>6}{np.median(a_):>8.1f}{a_.mean():>8.1f}"
              f"{np.median(a_ / e_):>8.2f}{np.mean(a_ / e_ < 2):>7.2f}"
              f"{spearmanr(e_, a_).statistic:>6.2f}")
    print("per span: share with the largest edge step above the truth's (constrain True / False); "
          "what the constraint adds to it, mm/s: median, 95th pct, max")
    for m in LENGTHS:
        on, off = rows[(m, True)], rows[(m, False)]
        s_on, s_off = np.array(on["span_step"]), np.array(off["span_step"])
        tr = np.array(on["span_step_truth"])
        ok = np.isfinite(s_on) & np.isfinite(s_off) & np.isfinite(tr)
        add = s_on[ok] - s_off[ok]
        ids = np.array(on["span_id"])[ok]
        worst = np.argsort(-add)[:3]
        # what the constraint itself is to blame for: a step above both the truth's and the
        # unconstrained fill's (the fill's own steps are the fill's)
        over = s_on[ok] - np.maximum(s_off[ok], tr[ok])
        print(f"{m:>4} spans={int(ok.sum())} above truth {np.mean(s_on[ok] > tr[ok]):.2f} / "
              f"{np.mean(s_off[ok] > tr[ok]):.2f}; added {np.median(add):.0f} "
              f"{np.percentile(add, 95):.0f} {add.max():.0f}; above truth and fill "
              f"{np.mean(over > 0):.2f} (by > 100 mm/s {np.mean(over > 100):.2f}, largest "
              f"{max(over.max(), 0):.0f}); largest added at "
              + ", ".join(f"{ids[i]} (+{add[i]:.0f})" for i in worst))


if __name__ == "__main__":
    main()
