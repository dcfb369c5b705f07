"""Online (causal, look-ahead K) against offline (two-sided) fill error on real Azure Kinect gaps.

Gaps of 6 and 15 frames are cut into the observed (confidence MEDIUM) samples of the shared Azure
Kinect recordings, one joint or a hand chain at a time, at seeded random places with at least 10
observed frames on each side and not in the first or last second (the placement rules of
BENCHMARK.md). Each case is a window of +-2 s around the gap; the offline repair is
``skelfix.fill(window, method=M, max_gap_s=None)``, the online one
``skelfix.stream.run_causal(window, lookahead=K, method=M, max_gap_s=None)``. MED is the mean
Euclidean distance (mm) over the deleted entries, per gap, averaged over gaps.

Run::

    python benchmarks/stream_accuracy.py [--methods linear dsra] [--lookahead 0 3] [--reps 40]

Needs the shared recordings (SKELFIX_SHARED_DATA or ../shared/data next to the repository).
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import time
from pathlib import Path

import numpy as np

import skelfix
from skelfix.filling import methods
from skelfix.stream import run_causal

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("SKELFIX_SHARED_DATA", REPO.parent / "shared" / "data"))
FILES = ["azure_kinect/sevivi/squatting.csv.gz", "azure_kinect/sevivi/walking.csv.gz",
         "azure_kinect/sevivi/3d_hand_movement.csv.gz", "azure_kinect/pymocapviewer/azure_positions.csv"]
PATTERNS = {
    "one_joint": None,
    "hand_chain": ["WRIST_LEFT", "HAND_LEFT", "HANDTIP_LEFT", "THUMB_LEFT"],
    "leg_chain": ["KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT"],
}


def load() -> list[skelfix.Motion]:
    out = []
    for f in FILES:
        p = DATA / f
        if not p.exists():
            continue
        m = skelfix.read(p)
        for b in [m] if isinstance(m, skelfix.Motion) else m:
            pos = np.array(b.positions, copy=True)
            pos[~skelfix.observed_mask(b)] = np.nan
            out.append(b.replace(positions=pos, confidence=None))
    if not out:
        raise SystemExit(f"no recordings under {DATA}; set SKELFIX_SHARED_DATA")
    return out


def cases(motions, gap, pattern, reps, rng, context=60):
    sk = motions[0].skeleton
    out = []
    tries = 0
    while len(out) < reps and tries < reps * 200:
        tries += 1
        mi = int(rng.integers(len(motions)))
        m = motions[mi]
        ok = ~np.isnan(m.positions[..., 0])
        if PATTERNS[pattern] is None:
            joints = [int(rng.integers(1, sk.n_joints))]
        else:
            joints = [sk.index(j) for j in PATTERNS[pattern]]
        lo, hi = 30 + 10, m.n_frames - 30 - 10 - gap
        if hi <= lo:
            continue
        s = int(rng.integers(lo, hi))
        if not ok[s - 10:s + gap + 10][:, joints].all():
            continue
        out.append((mi, joints, s, max(0, s - context), min(m.n_frames, s + gap + context)))
    return out


def med(est, truth, deleted):
    d = np.linalg.norm(est[deleted] - truth[deleted], axis=1)
    return float(np.nanmean(d)) * 1000, int(np.isnan(d).sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", nargs="+", default=["linear", "dsra"])
    ap.add_argument("--lookahead", nargs="+", type=int, default=[0, 3])
    ap.add_argument("--gaps", nargs="+", type=int, default=[6, 15])
    ap.add_argument("--patterns", nargs="+", default=list(PATTERNS))
    ap.add_argument("--reps", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--damping-s", type=float, default=None)
    ap.add_argument("--opt", nargs="*", default=[], metavar="KEY=VALUE",
                    help="other Compensator options, e.g. acceleration=False fit_frames=8")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    motions = load()
    extra = {} if args.damping_s is None else {"damping_s": args.damping_s}
    for kv in args.opt:
        k, v = kv.split("=", 1)
        extra[k] = ast.literal_eval(v)
    have = methods()
    rows = []
    for pattern in args.patterns:
        for gap in args.gaps:
            cs = cases(motions, gap, pattern, args.reps, np.random.default_rng(args.seed + gap))
            for method in args.methods:
                if method not in have:
                    continue
                off, on = [], {k: [] for k in args.lookahead}
                t0 = time.perf_counter()
                for mi, joints, s, a, b in cs:
                    m = motions[mi]
                    truth = m.positions[a:b]
                    deleted = np.zeros(truth.shape[:2], bool)
                    deleted[s - a:s - a + gap, joints] = True
                    inp = np.array(truth, copy=True)
                    inp[deleted] = np.nan
                    w = skelfix.Motion(positions=inp, time=m.time[a:b], skeleton=m.skeleton)
                    off.append(med(skelfix.fill(w, method=method, max_gap_s=None).positions, truth, deleted)[0])
                    for k in args.lookahead:
                        e, _ = med(run_causal(w, lookahead=k, method=method, max_gap_s=None, **extra).positions,
                                   truth, deleted)
                        on[k].append(e)
                row = {"pattern": pattern, "gap_frames": gap, "method": method, "n_gaps": len(cs),
                       "offline_med_mm": float(np.mean(off)),
                       **{f"online_k{k}_med_mm": float(np.nanmean(v)) for k, v in on.items()},
                       **{f"ratio_k{k}": float(np.nanmean(v) / np.mean(off)) for k, v in on.items()},
                       "seconds": time.perf_counter() - t0}
                rows.append(row)
                if not args.json:
                    ks = "  ".join(f"K={k}: {row[f'online_k{k}_med_mm']:7.1f} mm ({row[f'ratio_k{k}']:.2f}x)"
                                   for k in args.lookahead)
                    print(f"{pattern:10s} {gap:3d} fr  {method:8s} n={len(cs):3d}  "
                          f"offline {row['offline_med_mm']:7.1f} mm"
                          f"  {ks}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
