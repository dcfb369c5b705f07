"""Speed of ``skelfix.repair`` on a 10-minute, 32-joint Azure Kinect recording.

A real recording is tiled to ``--minutes`` (default 10 min = 18 000 frames at 30 Hz), keeping its
confidence (its real LOW/NONE runs become the gaps to fill), and repaired with the default
pipeline (detect missing + low confidence -> mask -> dsra -> bone-length constraint). Prints the
best of ``--repeat`` wall-clock times. Pin to one core with ``taskset -c 0``.

Run::

    taskset -c 0 python benchmarks/repair_speed.py PATH/TO/squatting.csv.gz [--method dsra]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import skelfix
from skelfix import Motion


def tiled(path: str, minutes: float) -> Motion:
    m = skelfix.read(path)
    if isinstance(m, list):
        m = m[0]
    n = int(round(minutes * 60 * 30))
    reps = int(np.ceil(n / m.n_frames))
    pos = np.concatenate([np.asarray(m.positions)] * reps)[:n]
    conf = None if m.confidence is None else np.concatenate([np.asarray(m.confidence)] * reps)[:n]
    return Motion(positions=pos, time=np.arange(n) / 30.0, skeleton=m.skeleton, confidence=conf,
                  meta={"source": f"{path} tiled x{reps}"})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("recording")
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--method", default="dsra")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-gap-s", type=float, default=1.0)
    ap.add_argument("--no-expected-error", action="store_true",
                    help="repair(expected_error=False): no pseudo-gap pass for the report")
    args = ap.parse_args()
    m = tiled(args.recording, args.minutes)
    best = np.inf
    rep = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        _, rep = skelfix.repair(m, method=args.method, max_gap_s=args.max_gap_s,
                                expected_error=not args.no_expected_error)
        best = min(best, time.perf_counter() - t0)
    assert rep is not None
    print(f"{m.n_frames} frames x {m.n_joints} joints ({args.minutes:g} min), method={args.method}: "
          f"expected_error={not args.no_expected_error}: "
          f"repair {best:.3f} s (best of {args.repeat}), {m.n_frames / best:,.0f} frames/s; "
          f"{len(rep.filled)} gaps filled ({rep.totals['filled']} samples), "
          f"{len(rep.left_missing)} spans left missing")


if __name__ == "__main__":
    main()
