"""Does the constraint undo the fill? Per bench row and per filled span, on saved gap cases.

Fills the cases of a saved mask file (``skelfix bench --save-masks``, or the shared ``masks_A.json``)
exactly as ``skelfix bench`` does (same windows, same lengths), then runs the constraint stage as
``skelfix repair`` does (:func:`skelfix.constrain.constrain_array`, edge-following targets) and
prints, per method:

* rows (group, pattern, gap) whose constrained MED is above the raw fill's by more than 0.5 %,
  and the largest;
* rows whose bone error after the stage (mean distance of the length to the interval the stage
  aims at, :func:`skelfix.constrain.length_targets`) is at most 1 mm; mean and largest row;
* per filled span (each joint's run of deleted frames): the share whose largest edge step
  (velocity change across frames e-2..e at each edge e, as ``benchmarks/constrain_repair.py``)
  is above the truth's, raw and constrained, and the share whose constrained step is above both
  the truth's and the raw fill's, at all and by more than 10 / 50 / 100 mm/s (the steps the
  constraint is to blame for);
* the correction's own kick: per span, the largest velocity change (mm/s) that the correction
  (constrained minus raw, 0 in the observed frames beside the span) makes between two frames;
  share of spans above 300 mm/s.

Run::

    python benchmarks/constrain_spans.py ../shared/data masks_A.json --methods dsra,average \\
        --patterns joint,chain [--save-fills fills.pkl | --fills fills.pkl]

``--save-fills`` keeps the raw fills (a few tens of MB a method) so that a change to the
constraint stage can be scored again with ``--fills`` without filling again.
"""

from __future__ import annotations

import argparse
import pickle
from collections import defaultdict
from typing import Any

import numpy as np

from skelfix.bench.data import load
from skelfix.bench.gaps import load_cases
from skelfix.bench.metrics import score_gap
from skelfix.bench.run import DEFAULTS, _spread, case_window
from skelfix.calibrate import bone_lengths
from skelfix.constrain import constrain_array, length_targets
from skelfix.filling import fill, get_method
from skelfix.flags import runs
from skelfix.skeleton import Skeleton


def _fills(data: str, masks: str, methods: list[str], patterns: list[str]) -> dict[str, Any]:
    seqs, _ = load([data])
    all_seqs = list(seqs)
    seqs = _spread(all_seqs, DEFAULTS["sequences_per_group"])
    by_id = {s.id: s for s in seqs}
    cases = [c for c in load_cases(masks, joints={s.id: list(s.truth.joints) for s in all_seqs})
             if c.sequence in by_id and c.pattern in patterns]
    out: dict[str, Any] = {"lengths": {s.id: bone_lengths(s.truth) for s in seqs},
                           # (name, joints, parents): a Skeleton does not pickle
                           "skeletons": {s.id: (s.truth.skeleton.name, list(s.truth.joints),
                                                list(s.truth.skeleton.parents)) for s in seqs},
                           "fills": {}}
    try:
        from threadpoolctl import threadpool_limits
        limit: Any = threadpool_limits(1)
    except ImportError:   # (the bench extra is not installed: BLAS as it is)
        limit = None
    try:
        for name in methods:
            meth = get_method(name)
            rows = []
            for c in cases:
                s = by_id[c.sequence]
                _, truth, deleted, m_in = case_window(s, c, DEFAULTS["context_s"])
                got = fill(m_in, method=meth, max_gap_s=None)
                rows.append({"seq": c.sequence, "group": s.group, "pattern": c.pattern,
                             "gap": c.gap_frames, "fill": np.asarray(got.positions).copy(),
                             "truth": np.asarray(truth).copy(), "deleted": deleted,
                             "time": np.asarray(m_in.time).copy()})
            out["fills"][name] = rows
    finally:
        if limit is not None:
            limit.unregister()
    return out


def _steps(x: np.ndarray, t: np.ndarray, j: int, a: int, b: int) -> list[float]:
    res = []
    for e in (a, b):
        if e - 2 < 0 or e + 1 > x.shape[0] - 1:
            continue
        v = np.diff(x[e - 2:e + 1, j], axis=0) / np.diff(t[e - 2:e + 1])[:, None]
        res.append(float(np.linalg.norm(v[1] - v[0]) * 1000.0))
    return res


def _score(d: dict[str, Any], name: str) -> None:
    rows: dict[tuple[str, str, int], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    spans: list[tuple[float, float, float, float]] = []
    for c in d["fills"][name]:
        sk, cal = Skeleton.generic(*d["skeletons"][c["seq"]]), d["lengths"][c["seq"]]
        x, truth, dele, t = c["fill"], c["truth"], c["deleted"], c["time"]
        mov = dele & np.isfinite(x[..., 0])
        cp = constrain_array(x, mov, sk, cal, t)
        goal, band = length_targets(x, mov, sk, cal, t)
        s0 = score_gap(x, truth, dele, t, parents=sk.parents, edges=False)
        s1 = score_gap(cp, truth, dele, t, parents=sk.parents, bone_lengths_m=goal,
                       bone_tolerance_m=band, edges=False)
        r = rows[(c["group"], c["pattern"], c["gap"])]
        r["raw"].append(s0.med_mm)
        r["con"].append(s1.med_mm)
        r["bone"] += s1.bone_err_mm
        dt = float(np.median(np.diff(t)))
        for j in np.flatnonzero(dele.any(axis=0)):
            for a, b in runs(dele[:, j]):
                st = _steps(truth, t, j, a, b)
                if not st:
                    continue
                lo, hi = max(a - 1, 0), min(b + 1, x.shape[0])
                corr = np.nan_to_num(cp[lo:hi, j] - x[lo:hi, j])
                kick = (float(np.linalg.norm(np.diff(corr, 2, axis=0), axis=1).max()) * 1e3 / dt
                        if corr.shape[0] > 2 else 0.0)
                spans.append((max(st), max(_steps(x, t, j, a, b)), max(_steps(cp, t, j, a, b)), kick))
    worse = [(k, np.mean(r["raw"]), np.mean(r["con"])) for k, r in rows.items()
             if np.mean(r["con"]) > 1.005 * np.mean(r["raw"])]
    bone = [float(np.mean(r["bone"])) if r["bone"] else 0.0 for r in rows.values()]
    sp = np.array(spans)
    tr, rw, cn, kick = sp.T
    over = cn - np.maximum(tr, rw)
    top = max(worse, key=lambda w: w[2] / w[1], default=None)
    print(f"{name}: {len(worse)} of {len(rows)} rows constrained > raw (+0.5 %)"
          + ("" if top is None else f", largest {' '.join(map(str, top[0]))} {top[1]:.2f} -> "
             f"{top[2]:.2f} mm ({100 * (top[2] / top[1] - 1):+.1f} %)")
          + f"; bone err <= 1 mm in {sum(b <= 1.0 for b in bone)} of {len(bone)} rows (mean "
          f"{np.mean(bone):.2f}, largest {max(bone):.2f} mm); MED mean over rows raw "
          f"{np.mean([np.mean(r['raw']) for r in rows.values()]):.2f}, constrained "
          f"{np.mean([np.mean(r['con']) for r in rows.values()]):.2f} mm")
    print(f"  {sp.shape[0]} spans: edge step above the truth's, raw {np.mean(rw > tr):.3f}, "
          f"constrained {np.mean(cn > tr):.3f}; constrained above truth and raw "
          f"{np.mean(over > 0):.3f} (by > 10 / 50 / 100 mm/s {np.mean(over > 10):.3f} / "
          f"{np.mean(over > 50):.3f} / {np.mean(over > 100):.3f}); correction kick median "
          f"{np.median(kick):.0f}, 95th pct {np.percentile(kick, 95):.0f} mm/s, share > 300 mm/s "
          f"{np.mean(kick > 300):.3f}")
    for k, a, b in sorted(worse, key=lambda w: -w[2] / w[1]):
        print(f"    {' '.join(map(str, k))}: {a:.2f} -> {b:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="?")
    ap.add_argument("masks", nargs="?")
    ap.add_argument("--methods", default="dsra")
    ap.add_argument("--patterns", default="joint,chain")
    ap.add_argument("--save-fills", default=None)
    ap.add_argument("--fills", default=None, help="score fills saved with --save-fills")
    args = ap.parse_args()
    if args.fills:
        with open(args.fills, "rb") as f:
            d = pickle.load(f)
    else:
        if not (args.data and args.masks):
            ap.error("give DATA and MASKS (or --fills)")
        d = _fills(args.data, args.masks, args.methods.split(","), args.patterns.split(","))
        if args.save_fills:
            with open(args.save_fills, "wb") as f:
                pickle.dump(d, f)
    for name in d["fills"]:
        _score(d, name)


if __name__ == "__main__":
    main()
