"""Summaries of a ``skelfix bench --json`` file, as printed in ``docs/benchmarks.md``.

Reads the records of one benchmark run and prints, as markdown:

* per group, the best method per row (two-sided) and dsra's ratio to the best baseline;
* the issue-4 target table: each method's MED pooled over a group's gaps (every pattern, gaps shorter
  than 15 frames and 15+ frames) over the pooled MED of the best per-coordinate interpolation
  (linear, pchip, spline) of each row, and the worst single row;
* bone-length error in the filled frames, fill only and after the repair's constraint stage;
* the peers (``gapfill_*``) against our versions of the same methods, on the same gaps.

Run::

    python benchmarks/bench_summary.py out.json
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import Counter, defaultdict

INTERP = ("linear", "pchip", "spline")
BASELINES = ("linear", "pchip", "spline", "pattern", "rigid", "pca", "kalman",
             "gapfill_spline", "gapfill_pattern", "gapfill_rigid")
PEERS = (("spline", "gapfill_spline"), ("pattern", "gapfill_pattern"), ("rigid", "gapfill_rigid"))


def _complete(r: dict) -> bool:
    return r.get("med_mm") is not None and (r.get("filled_share") is None or r["filled_share"] >= 0.999)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json")
    args = ap.parse_args()
    data = json.load(open(args.json))
    recs = [r for r in data["records"] if r["mode"] == "two-sided" and not r.get("error")]
    rows: dict[tuple, dict[str, dict]] = defaultdict(dict)
    for r in recs:
        rows[(r["group"], r["pattern"], r["gap_frames"])][r["method"]] = r
    groups = sorted({k[0] for k in rows})
    ours = [m for m in ("auto", "dsra", "static", "dynamic") if any(m in v for v in rows.values())]

    print("| group | rows | best method per row (count) | dsra / best baseline: median (min-max) |")
    print("|---|---:|---|---|")
    for g in groups:
        keys = [k for k in rows if k[0] == g]
        best = Counter()
        ratios = []
        for k in keys:
            v = {m: r for m, r in rows[k].items() if _complete(r)}
            if not v:
                continue
            best[min(v, key=lambda m: v[m]["med_mm"])] += 1
            bb = min((v[m]["med_mm"] for m in BASELINES if m in v), default=None)
            if bb and "dsra" in v:
                ratios.append(v["dsra"]["med_mm"] / bb)
        counts = ", ".join(f"{m} {n}" for m, n in best.most_common())
        rr = f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})" if ratios else "-"
        print(f"| {g} | {len(keys)} | {counts} | {rr} |")

    print()
    print("| group | gaps | rows | " + " | ".join(f"{m}: pooled (worst row)" for m in ours) + " |")
    print("|---|---|---:|" + "---:|" * len(ours))
    for g in groups:
        for cls, test in (("< 15 frames", lambda n: n < 15), ("15+ frames", lambda n: n >= 15)):
            keys = [k for k in rows if k[0] == g and test(k[2])]
            cells = []
            for m in ours:
                num = den = 0.0
                worst = 0.0
                for k in keys:
                    v = rows[k]
                    if m not in v or not all(i in v for i in INTERP):
                        continue
                    bi = min(v[i]["med_mm"] for i in INTERP)
                    n = v[m]["n_gaps"]
                    num += v[m]["med_mm"] * n
                    den += bi * n
                    worst = max(worst, v[m]["med_mm"] / bi)
                cells.append(f"{num / den:.2f} ({worst:.2f})" if den else "-")
            print(f"| {g} | {cls} | {len(keys)} | " + " | ".join(cells) + " |")

    show = [m for m in ("pchip", "spline", "rigid", "pca", "kalman", "static", "dsra", "auto")
            if any(m in v for v in rows.values())]
    for key in ("bone_err_mm", "bone_err_constrained_mm"):
        if not any(v[m].get(key) is not None for v in rows.values() for m in v):
            continue
        print(f"\n{key} (mean over the group's gaps)\n")
        print("| group | " + " | ".join(show) + " |")
        print("|---|" + "---:|" * len(show))
        for g in groups:
            cells = []
            for m in show:
                rs = [v[m] for k, v in rows.items() if k[0] == g and m in v and v[m].get(key) is not None]
                n = sum(r["n_gaps"] for r in rs)
                cells.append(f"{sum(r[key] * r['n_gaps'] for r in rs) / n:.2f}" if n else "-")
            print(f"| {g} | " + " | ".join(cells) + " |")

    print()
    print("| ours | peer | rows compared | within 5 % | peer/ours MED min - max | rows where the peer left gaps |")
    print("|---|---|---:|---:|---|---:|")
    for a, b in PEERS:
        ratios, partial = [], 0
        for v in rows.values():
            if a in v and b in v:
                if not _complete(v[b]):
                    partial += 1
                    continue
                ratios.append(v[b]["med_mm"] / v[a]["med_mm"])
        if ratios:
            within = sum(abs(x - 1) <= 0.05 for x in ratios)
            print(f"| `{a}` | `{b}` | {len(ratios)} | {within} | {min(ratios):.3f} - {max(ratios):.3f} | {partial} |")


if __name__ == "__main__":
    main()
