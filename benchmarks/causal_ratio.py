"""Online/offline ratio per (group, pattern, gap) row: causal MED over two-sided MED, same gaps.

Reads ``skelfix bench --json`` outputs (one holding the two-sided records of a method, one the
causal records; they may be the same file) made on the same ``--masks`` and prints, per row, the
two-sided MED, the causal MED and their ratio, marking rows above ``--limit`` (issue 10: 1.5).

Run::

    python benchmarks/causal_ratio.py TWO_SIDED.json CAUSAL.json [--method pchip]
        [--causal-method pchip] [--limit 1.5] [--markdown]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def rows(path: str, method: str, mode: str) -> dict[tuple[str, str, int], dict]:
    recs = json.loads(Path(path).read_text())["records"]
    return {(r["group"], r["pattern"], int(r["gap_frames"])): r for r in recs
            if r["method"] == method and r["mode"] == mode and r.get("med_mm") is not None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("two_sided")
    ap.add_argument("causal", nargs="+", help="causal JSON files (several: one column each)")
    ap.add_argument("--method", default="pchip", help="the two-sided method")
    ap.add_argument("--causal-method", default=None, help="the causal method (default: --method)")
    ap.add_argument("--limit", type=float, default=1.5)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    off = rows(args.two_sided, args.method, "two-sided")
    ons = [rows(p, args.causal_method or args.method, "causal") for p in args.causal]
    keys = sorted(set(off).intersection(*ons))
    names = [Path(p).stem for p in args.causal]
    if args.markdown:
        cols = " | ".join(f"causal {n} (ratio)" for n in names)
        print(f"| group | pattern | gap | n | two-sided MED | {cols} |")
        print("|---|---|---:|---:|---:|" + "---:|" * len(names))
    worst = [0.0] * len(names)
    fails = [0] * len(names)
    for k in keys:
        o = off[k]["med_mm"]
        cells = []
        for i, on in enumerate(ons):
            c = on[k]["med_mm"]
            r = c / o
            worst[i] = max(worst[i], r)
            fails[i] += r > args.limit
            mark = "**" if r > args.limit else ""
            cells.append(f"{c:.1f} ({mark}{r:.2f}{mark})" if args.markdown
                         else f"{c:8.1f} {r:5.2f}{'*' if mark else ' '}")
        if args.markdown:
            print(f"| {k[0]} | {k[1]} | {k[2]} | {off[k]['n_gaps']} | {o:.1f} | " + " | ".join(cells) + " |")
        else:
            print(f"{k[0]:10s} {k[1]:6s} {k[2]:3d} {off[k]['n_gaps']:4d} {o:8.1f}  " + "  ".join(cells))
    gaps = sorted({k[2] for k in keys})
    for i, (n, w, f) in enumerate(zip(names, worst, fails, strict=True)):
        rs = [ons[i][k]["med_mm"] / off[k]["med_mm"] for k in keys]
        per_gap = ", ".join(f"{g}: {np.median([r for k, r in zip(keys, rs, strict=True) if k[2] == g]):.2f}"
                            for g in gaps)
        print(f"{n}: worst ratio {w:.2f}, rows above {args.limit}: {f} of {len(keys)}, median ratio "
              f"{np.median(rs):.2f} (by gap {per_gap})")


if __name__ == "__main__":
    main()
