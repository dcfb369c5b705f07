"""Live latency of the compensator: per-frame p50 / p99 for N bodies on the most occluded take.

Picks, among the recordings given (default: the shared Azure Kinect takes), the one with the
largest share of joints not observed (missing or confidence below the observed threshold), prints
that share for every take, then replays N copies of its first body (copy i shifted i m along x and
rotated in time by i/N of the take, as ``skelfix stream --bodies N`` does) through one
:class:`skelfix.stream.Compensator` and reports, per frame of all N bodies, the wall time and the
thread CPU time: median, p99, max (ms). Repeats the replay ``--rounds`` times in one process and
pools the frames (the first round is a warm-up, dropped).

Run the "before" in the same session with another source tree first on ``PYTHONPATH``::

    PYTHONPATH=src python benchmarks/stream_latency.py [--bodies 6] [--lookahead 3] [--model pose]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import skelfix
from skelfix.motion import observed_mask
from skelfix.stream import Compensator

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("SKELFIX_SHARED_DATA", REPO.parent / "shared" / "data"))


def occlusion(path: Path) -> tuple[float, skelfix.Motion]:
    m = skelfix.read(path)
    m = m[0] if isinstance(m, list) else m
    return float(1.0 - observed_mask(m).mean()), m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--bodies", type=int, default=6)
    ap.add_argument("--lookahead", type=int, default=3)
    ap.add_argument("--method", default="pchip")
    ap.add_argument("--model", default=None, help="Compensator model (default: its default)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    files = args.files or sorted(p for p in (DATA / "azure_kinect").rglob("*")
                                 if p.name.endswith((".csv.gz", "positions.csv")))
    shares = {str(p): occlusion(p) for p in files}
    for p, (sh, m) in shares.items():
        print(f"{Path(p).name:28s} {m.n_frames:5d} frames, not observed {100 * sh:5.1f} %")
    path = max(shares, key=lambda p: shares[p][0])
    m = shares[path][1]
    n, nb = m.n_frames, args.bodies
    pos = np.array(m.positions)
    conf = None if m.confidence is None else np.array(m.confidence)
    shift = [(i * n) // nb for i in range(nb)]
    opts = {} if args.model is None else {"model": args.model}
    wall: list[float] = []
    cpu: list[float] = []
    for rnd in range(args.rounds + 1):
        comp = Compensator(m.skeleton, lookahead=args.lookahead, method=args.method, **opts)
        t0 = float(m.time[0])
        dt = float(np.median(np.diff(m.time)))
        for f in range(n):
            t = t0 + (rnd * n + f) * dt
            c0, u0 = time.perf_counter(), time.thread_time()
            for b in range(nb):
                g = (f + shift[b]) % n
                p = pos[g] + np.array([float(b), 0.0, 0.0])
                comp.push(p, None if conf is None else conf[g], t=t, body=b)
            if rnd:
                wall.append(time.perf_counter() - c0)
                cpu.append(time.thread_time() - u0)
        comp.flush()
    w, c = np.array(wall) * 1e3, np.array(cpu) * 1e3
    res = {"take": Path(path).name, "not_observed": round(shares[path][0], 4), "bodies": nb,
           "lookahead": args.lookahead, "method": args.method, "model": args.model or "default",
           "frames": int(w.size), "load_average": round(os.getloadavg()[0], 2),
           "wall_ms": {q: round(float(np.percentile(w, v)), 3) for q, v in (("p50", 50), ("p99", 99))}
           | {"max": round(float(w.max()), 3)},
           "cpu_ms": {q: round(float(np.percentile(c, v)), 3) for q, v in (("p50", 50), ("p99", 99))}
           | {"max": round(float(c.max()), 3)},
           "skelfix": str(Path(skelfix.__file__).parent)}
    if args.json:
        print(json.dumps(res))
    else:
        print(f"{res['take']}, {nb} bodies, K={args.lookahead}, {args.method}, model {res['model']}, "
              f"{res['frames']} frames, load {res['load_average']}")
        print(f"wall p50 {res['wall_ms']['p50']:.2f} ms  p99 {res['wall_ms']['p99']:.2f} ms  "
              f"max {res['wall_ms']['max']:.2f} ms")
        print(f"cpu  p50 {res['cpu_ms']['p50']:.2f} ms  p99 {res['cpu_ms']['p99']:.2f} ms  "
              f"max {res['cpu_ms']['max']:.2f} ms")


if __name__ == "__main__":
    main()
