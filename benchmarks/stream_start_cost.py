"""Live compensator: thread time per started extrapolation and per frame that runs back-tests.

Replays N staggered copies of a take's first body (as ``stream_latency.py`` does: copy i shifted
i m along x and rotated in time by i/N of the take) through one
:class:`skelfix.stream.Compensator` and measures, with the thread CPU clock, the time spent in
each start of a lost joint's extrapolation (its dynamic model, length range and, with
``model="pose"``, the pose model and its leave-one-out residuals) and in each body-frame that runs
the back-tests queued by the previous one. Prints the mean per start and per back-test frame and
the mean per body-frame of the whole replay, the minimum over ``--rounds`` replays in one process
(the first replay, a warm-up, dropped). The instrumentation wraps two private methods of the
compensator, so the figures are for comparing two source trees alternated in one session::

    PYTHONPATH=src python benchmarks/stream_start_cost.py [--bodies 6] [--lookahead 3] [take]

The default take is the shared Azure take ``walking`` (``stream_latency.py``'s most occluded).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

import skelfix
from skelfix.stream import Compensator

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("SKELFIX_SHARED_DATA", REPO.parent / "shared" / "data"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", type=Path,
                    default=DATA / "azure_kinect" / "sevivi" / "walking.csv.gz")
    ap.add_argument("--bodies", type=int, default=6)
    ap.add_argument("--lookahead", type=int, default=3)
    ap.add_argument("--method", default="pchip")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()

    acc = {"start": 0.0, "bt": 0.0, "n_start": 0, "n_bt": 0}
    clock = time.thread_time
    start0 = Compensator._start_extrapolation
    bt0 = Compensator._run_backtests

    def start(self: Compensator, *a: Any, **k: Any) -> bool:
        t0 = clock()
        r = start0(self, *a, **k)
        acc["start"] += clock() - t0
        acc["n_start"] += 1
        return r

    def backtests(self: Compensator, s: Any) -> None:
        if not s.bt_todo:
            return bt0(self, s)
        t0 = clock()
        bt0(self, s)
        acc["bt"] += clock() - t0
        acc["n_bt"] += 1

    Compensator._start_extrapolation = start      # type: ignore[method-assign]
    Compensator._run_backtests = backtests        # type: ignore[method-assign]

    m = skelfix.read(args.file)
    m = m[0] if isinstance(m, list) else m
    pos = np.array(m.positions)
    conf = None if m.confidence is None else np.array(m.confidence)
    n, nb = m.n_frames, args.bodies
    shift = [(i * n) // nb for i in range(nb)]
    t0 = float(m.time[0])
    dt = float(np.median(np.diff(m.time)))
    per: list[tuple[float, float, float, int, int]] = []
    for rnd in range(args.rounds + 1):
        acc.update(start=0.0, bt=0.0, n_start=0, n_bt=0)
        comp = Compensator(m.skeleton, lookahead=args.lookahead, method=args.method)
        u0 = clock()
        for f in range(n):
            for b in range(nb):
                g = (f + shift[b]) % n
                comp.push(pos[g] + np.array([float(b), 0.0, 0.0]), None if conf is None else conf[g],
                          t=t0 + f * dt, body=b)
        comp.flush()
        total = clock() - u0
        if rnd:
            per.append((acc["start"] / max(acc["n_start"], 1), acc["bt"] / max(acc["n_bt"], 1),
                        total / (n * nb), int(acc["n_start"]), int(acc["n_bt"])))
    r = np.array(per)
    print(json.dumps({"take": args.file.name, "bodies": nb, "lookahead": args.lookahead,
                      "us_per_start": round(1e6 * float(r[:, 0].min()), 1),
                      "us_per_backtest_frame": round(1e6 * float(r[:, 1].min()), 1),
                      "us_per_body_frame": round(1e6 * float(r[:, 2].min()), 1),
                      "starts": int(r[0, 3]), "backtest_frames": int(r[0, 4]),
                      "load_average": round(os.getloadavg()[0], 2),
                      "skelfix": str(Path(skelfix.__file__).parent)}))


if __name__ == "__main__":
    main()
