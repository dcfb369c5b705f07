"""Velocity steps where a fill meets the observed data, with and without the C1 edge correction.

Fills the cases of a saved mask file (``skelfix bench --save-masks``, or ``masks_A.json``) exactly as
``skelfix bench`` does (same windows, same lengths, ``fill(..., max_gap_s=None)``), then applies
:func:`skelfix.filling._curves.c1_edges` to each raw fill (the correction ``fill(c1_edges=True)``
makes) and prints, per method and variant:

* per group, the MED pooled over the group's rows (MED x gap summed over rows) relative to the raw
  fill's, overall and for gaps of 3-6 / 15+ frames;
* per filled span (each joint's run of deleted frames): the share whose largest edge step (velocity
  change across frames e-2..e at each edge e, as ``benchmarks/constrain_spans.py`` of the constrain
  branch) is above the truth's, and the median step / truth's step.

Run::

    python benchmarks/edge_c1.py ../shared/data masks_A.json --methods dsra,pca,kalman,average \\
        --patterns joint,chain
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from typing import Any

import numpy as np

from skelfix.bench.data import load
from skelfix.bench.gaps import load_cases
from skelfix.bench.metrics import score_gap
from skelfix.bench.run import DEFAULTS, _spread, case_window
from skelfix.filling import fill, get_method
from skelfix.filling._curves import c1_edges
from skelfix.flags import runs

VARIANTS: dict[str, dict[str, Any]] = {
    "raw": {},
    "c1-nodb": {"fit": "linear", "deadband": 0.0},
    "c1": {"fit": "linear", "deadband": 1.0},
    "c1-f0.2": {"fit": "linear", "deadband": 1.0, "fade_s": 0.2},
    "c1-quad": {"fit": "quadratic", "deadband": 1.0},
}


def _steps(x: np.ndarray, t: np.ndarray, j: int, a: int, b: int, sym: bool) -> list[float]:
    """Velocity change (mm/s) across the edges of the span ``[a, b)`` of joint ``j``: across frames
    e-2..e at each edge e (``sym=False``, as ``constrain_spans.py``: at the end edge that is the
    fill's own last kink, one frame before the observed data), or across the frame where fill and
    data meet (``sym=True``: a-2..a at the start, b-1..b+1 at the end)."""
    res = []
    for e in (a, b):
        lo = e - 2 if (e == a or not sym) else e - 1
        if lo < 0 or lo + 3 > x.shape[0]:
            continue
        v = np.diff(x[lo:lo + 3, j], axis=0) / np.diff(t[lo:lo + 3])[:, None]
        res.append(float(np.linalg.norm(v[1] - v[0]) * 1000.0))
    return res


def _per_gap(total: float, med: dict[tuple[str, str, int], list[float]], g: str, lo: int,
             hi: int) -> float:
    """A pooled MED x gap sum over the group's rows of ``lo..hi`` frames, per frame of gap."""
    return total / max(1, sum(k[2] for k in med if k[0] == g and lo <= k[2] <= hi))


def sc_e(x: np.ndarray, truth: np.ndarray, deleted: np.ndarray, t: np.ndarray,
         parents: Any) -> list[float]:
    """The bench's ``vel_jump_mm_s`` values of one case (crossing velocity minus the truth's)."""
    return list(score_gap(x, truth, deleted, t, parents=parents, edges=True).vel_jump_mm_s)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("masks")
    ap.add_argument("--methods", default="dsra")
    ap.add_argument("--patterns", default="joint,chain")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args()
    variants = args.variants.split(",")
    seqs, _ = load([args.data])
    all_seqs = list(seqs)
    seqs = _spread(all_seqs, DEFAULTS["sequences_per_group"])
    by_id = {s.id: s for s in seqs}
    patterns = args.patterns.split(",")
    cases = [c for c in load_cases(args.masks, joints={s.id: list(s.truth.joints) for s in all_seqs})
             if c.sequence in by_id and c.pattern in patterns]
    try:
        from threadpoolctl import threadpool_limits
        limit: Any = threadpool_limits(1)
    except ImportError:
        limit = None
    for name in args.methods.split(","):
        # "average@pca+kalman": average with the C1 correction on those candidates' estimates
        base, _, c1c = name.partition("@")
        meth = get_method(base, **({"c1_candidates": tuple(c1c.split("+"))} if c1c else {}))
        med: dict[str, dict[tuple[str, str, int], list[float]]] = {v: defaultdict(list) for v in variants}
        spans: dict[str, list[tuple[float, float, float, float]]] = {v: [] for v in variants}
        vj: dict[str, list[float]] = {v: [] for v in variants}
        for c in cases:
            s = by_id[c.sequence]
            _, truth, deleted, m_in = case_window(s, c, DEFAULTS["context_s"])
            got = fill(m_in, method=meth, max_gap_s=None)
            raw = np.asarray(got.positions)
            t = np.asarray(m_in.time)
            observed = np.isfinite(np.asarray(m_in.positions)[..., 0])
            wrote = np.asarray(got.filled) & ~observed
            for v in variants:
                x = raw if v == "raw" else c1_edges(raw.copy(), observed, wrote, t, **VARIANTS[v])
                sc = score_gap(x, truth, deleted, t, parents=s.truth.skeleton.parents, edges=False)
                med[v][(s.group, c.pattern, c.gap_frames)].append(sc.med_mm if np.isfinite(sc.med_mm) else 0.0)
                for j in np.flatnonzero(deleted.any(axis=0)):
                    for a, b in runs(deleted[:, j]):
                        st, ss = _steps(truth, t, j, a, b, False), _steps(truth, t, j, a, b, True)
                        if st and len(ss) == len(st):
                            spans[v].append((max(st), max(_steps(x, t, j, a, b, False)),
                                             max(ss), max(_steps(x, t, j, a, b, True))))
                vj[v] += sc_e(x, truth, deleted, t, s.truth.skeleton.parents)
        groups = sorted({k[0] for k in med["raw"]})

        def pooled(v: str, g: str, lo: int, hi: int, med: dict[str, Any] = med) -> float:
            return float(sum(np.mean(r) * k[2] for k, r in med[v].items()
                             if k[0] == g and lo <= k[2] <= hi))

        for v in variants:
            sp = np.array(spans[v])
            sp = sp[np.isfinite(sp).all(axis=1)]
            tr, fl, trs, fls = sp.T
            parts = []
            for g in groups:
                r = [pooled(v, g, lo, hi) / max(pooled("raw", g, lo, hi), 1e-12)
                     for lo, hi in ((0, 10**6), (3, 6), (15, 10**6))]
                parts.append(f"{g} {r[0]:.4f} ({r[1]:.4f}/{r[2]:.4f})")
            print(f"{name:8s} {v:8s} spans {sp.shape[0]}: step > truth {np.mean(fl > tr):.3f} "
                  f"(at the meeting frame {np.mean(fls > trs):.3f}), median step/truth "
                  f"{np.median(fl / np.maximum(tr, 1e-9)):.2f} ({np.median(fls / np.maximum(trs, 1e-9)):.2f}),"
                  f" bench vel_jump mean {np.mean(vj[v]):.0f} mm/s | pooled MED (mm, 3-6 / 15+) "
                  + "; ".join(f"{g} {_per_gap(pooled(v, g, 3, 6), med[v], g, 3, 6):.2f} / "
                              f"{_per_gap(pooled(v, g, 15, 10**6), med[v], g, 15, 10**6):.2f}"
                              for g in groups)
                  + " | pooled MED / raw "
                  "(3-6/15+): " + "; ".join(parts), flush=True)
    if limit is not None:
        limit.unregister()


if __name__ == "__main__":
    main()
