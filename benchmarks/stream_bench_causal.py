"""The benchmark's causal mode at look-ahead K: online against offline MED on the same gaps.

Runs :func:`skelfix.bench.run_benchmark` (the code behind ``skelfix bench``) in both modes on the
same simulated gaps, the causal mode replaying each case through
:func:`skelfix.stream.run_causal` with ``lookahead=K`` (as ``skelfix bench --lookahead K`` does),
and prints per method, pattern and gap length the two-sided MED, the causal MED and their ratio.

Run::

    python benchmarks/stream_bench_causal.py [--lookahead 3] [--methods linear dsra] [--reps 10]
        [--data DIR ...]   # default: the shared Azure Kinect recordings
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from skelfix.bench import run_benchmark

REPO = Path(__file__).resolve().parent.parent
DATA = Path(os.environ.get("SKELFIX_SHARED_DATA", REPO.parent / "shared" / "data"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lookahead", type=int, default=3)
    ap.add_argument("--methods", nargs="+", default=["linear", "pchip", "kalman", "dsra"])
    ap.add_argument("--gaps", nargs="+", type=int, default=[6, 15])
    ap.add_argument("--patterns", nargs="+", default=["joint", "chain"])
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", nargs="+", default=[str(DATA / "azure_kinect")])
    ap.add_argument("--json", default=None, help="also write the records to this file")
    args = ap.parse_args()

    res = run_benchmark(args.data, methods=args.methods, gap_frames=args.gaps, patterns=args.patterns,
                        modes=["two-sided", "causal"], reps=args.reps, seed=args.seed,
                        sequences_per_group=0, causal_methods="all", lookahead=args.lookahead)
    recs = list(res)
    by = {(r["method"], r["group"], r["pattern"], r["gap_frames"], r["mode"]): r for r in recs}
    print(f"causal mode with lookahead {args.lookahead}; {res.meta['n_cases']} gap cases")
    print(f"{'method':8s} {'group':8s} {'pattern':8s} {'gap':>4s} {'n':>4s} {'two-sided':>10s} "
          f"{'causal':>8s} {'ratio':>6s}")
    for (m, g, p, gf, md), r in sorted(by.items()):
        if md != "two-sided":
            continue
        c = by.get((m, g, p, gf, "causal"))
        if c is None or r.get("med_mm") is None or c.get("med_mm") is None:
            err = (c or {}).get("error") or r.get("error")
            print(f"{m:8s} {g:8s} {p:8s} {gf:4d}  -- {err}")
            continue
        print(f"{m:8s} {g:8s} {p:8s} {gf:4d} {r['n_gaps']:4d} {r['med_mm']:10.1f} {c['med_mm']:8.1f} "
              f"{c['med_mm'] / r['med_mm']:6.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"lookahead": args.lookahead, "records": recs,
                                               "meta": res.meta}, default=str, indent=1))


if __name__ == "__main__":
    main()
