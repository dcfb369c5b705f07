"""``average`` on a long take with many gaps per class (issue 10, avg-gate).

Tiles a recording to ``--minutes`` (``repair_speed.tiled``), hides up to 300 drawn (seeded) stretches
of 4, 8, 15 or 25 frames on six limb joints (observed, with 3 observed frames either side, apart
from the other hidden stretches of the joint), runs ``skelfix.repair(method=--method)`` and prints
its CPU seconds and the median and mean error (mm) of the hidden stretches.

Run::

    OPENBLAS_NUM_THREADS=1 python benchmarks/average_long_take.py \\
        ../shared/data/azure_kinect/sevivi/walking.csv.gz --seed 0 [--minutes 10] [--method average]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import skelfix
from skelfix.motion import observed_mask

sys.path.insert(0, str(Path(__file__).resolve().parent))
from repair_speed import tiled  # noqa: E402

JOINTS = ("ELBOW_LEFT", "WRIST_LEFT", "ELBOW_RIGHT", "WRIST_RIGHT", "KNEE_LEFT", "KNEE_RIGHT")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", default="average")
    args = ap.parse_args()
    m = tiled(args.recording, args.minutes)
    rng = np.random.default_rng(args.seed)
    obs = observed_mask(m)
    truth = np.asarray(m.positions)
    js = [m.joints.index(n) for n in JOINTS]
    hide = np.zeros_like(obs)
    spans = []
    for _ in range(300):
        j = int(rng.choice(js))
        L = int(rng.choice([4, 8, 15, 25]))
        a = int(rng.integers(5, m.n_frames - L - 5))
        if obs[a - 3:a + L + 3, j].all() and not hide[a - L - 3:a + 2 * L + 3, j].any():
            hide[a:a + L, j] = True
            spans.append((j, a, a + L))
    pos = np.where(hide[..., None], np.nan, truth)
    t0 = time.process_time()
    out, _ = skelfix.repair(m.replace(positions=pos), method=args.method)
    cpu = time.process_time() - t0
    x = np.asarray(out.positions)
    e = np.array([np.linalg.norm(x[a:b, j] - truth[a:b, j], axis=1).mean() * 1e3 for j, a, b in spans])
    print(f"method={args.method} seed={args.seed} cpu_s={cpu:.2f} spans={len(spans)} "
          f"median_mm={np.median(e):.2f} mean_mm={e.mean():.2f}")


if __name__ == "__main__":
    main()
