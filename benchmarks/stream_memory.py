"""Memory of the online compensator over a long session: it must stay flat.

A synthetic session is tiled from the bundled real Azure Kinect clip (10 s of squats with real
LOW-confidence stretches, so the fill and the extrapolation run throughout): the clip is repeated
with its time stamps shifted until the session lasts ``--hours`` (default 1 h = 108,000 frames at
30 Hz), for ``--bodies`` bodies at once. Every ``--every-min`` minutes of session time the memory
traced by :mod:`tracemalloc` (current, and peak since the previous checkpoint) is printed; a
compensator with bounded state shows the same figure at every checkpoint.

Run::

    python benchmarks/stream_memory.py [--hours 1] [--bodies 1] [--method linear] [--lookahead 3]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

import skelfix
from skelfix.io import example_path
from skelfix.stream import Compensator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--bodies", type=int, default=1)
    ap.add_argument("--method", default="linear")
    ap.add_argument("--lookahead", type=int, default=3)
    ap.add_argument("--every-min", type=float, default=5.0)
    args = ap.parse_args()

    m = skelfix.read(example_path())
    assert isinstance(m, skelfix.Motion)
    pos, conf = np.array(m.positions), np.array(m.confidence)
    period = float(np.median(np.diff(m.time)))
    n_clip = m.n_frames
    n_total = int(round(args.hours * 3600 / period))
    comp = Compensator(m.skeleton, lookahead=args.lookahead, method=args.method)

    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    print(f"session: {n_total} frames ({args.hours:g} h at {1 / period:.1f} Hz), {args.bodies} bodies x "
          f"{m.n_joints} joints, method {args.method}, lookahead {args.lookahead}; clip of {n_clip} frames "
          f"tiled; tracemalloc baseline {base / 1024:.1f} KiB")
    print(f"{'session min':>11} {'frames':>9} {'current KiB':>12} {'peak KiB':>9} {'emitted':>9} {'wall s':>7}")
    every = int(round(args.every_min * 60 / period))
    emitted = 0
    t0 = time.perf_counter()
    rows = []
    for f in range(n_total):
        k = f % n_clip
        t = f * period
        for b in range(args.bodies):
            emitted += len(comp.push(pos[k] + b, conf[k], t=t, body=b))
        if (f + 1) % every == 0 or f == n_total - 1:
            cur, peak = tracemalloc.get_traced_memory()
            tracemalloc.reset_peak()
            rows.append(cur - base)
            print(f"{(f + 1) * period / 60:11.1f} {f + 1:9d} {(cur - base) / 1024:12.1f} "
                  f"{(peak - base) / 1024:9.1f} {emitted:9d} {time.perf_counter() - t0:7.1f}", flush=True)
    emitted += len(comp.flush())
    tracemalloc.stop()
    grow = (rows[-1] - rows[0]) / 1024 if len(rows) > 1 else 0.0
    print(f"emitted {emitted} frames; traced memory change from the first checkpoint to the last: "
          f"{grow:+.1f} KiB; fill calls {comp.stats['fill_calls']}, "
          f"body-frames extrapolated {comp.stats['extrapolated']}")


if __name__ == "__main__":
    main()
