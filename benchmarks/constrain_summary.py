"""Before/after of the constraint stage from ``skelfix bench --json`` runs on the same gaps.

Give one run made with ``--constrain-targets edges`` (what ``skelfix repair`` does) and one with
``--constrain-targets calibrated`` (the earlier stage), same data, seed and settings. Prints per
group and method, pooled over the patterns and the gaps shorter than 15 frames / 15 and longer:
the mean per-gap MED of the fill, after the calibrated-length stage and after the edge-following
stage (mm), the bone error after the stage against its own targets (mm), and the velocity jump at
the gap edges against the truth's (mm/s) of the fill and after each stage.

Run::

    skelfix bench --data DIR --methods dsra,pchip --gaps 3,6,15,30 --patterns joint,chain \\
        --modes two-sided --seed 0 --constrain-targets edges --json edges.json
    skelfix bench ... --constrain-targets calibrated --json calibrated.json
    python benchmarks/constrain_summary.py edges.json calibrated.json

With ``--rows`` and one run: per method, the (group, pattern, gap) rows whose constrained MED
(``med_constrained_mm``, what ``repair`` writes) is above the raw fill's (``med_mm``) by more than
0.5 %, the largest of them, the bone error after the stage against its targets (mean over the
rows and largest row, mm) and the velocity jump at the gap edges (against the truth's, pooled over
the rows) of the fill and after the stage::

    python benchmarks/constrain_summary.py run.json --rows
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict


def _pool(recs: list[dict], key: str) -> float | None:
    vals = [(r[key], r["n_gaps"]) for r in recs if r.get(key) is not None]
    n = sum(w for _, w in vals)
    return sum(v * w for v, w in vals) / n if n else None


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.0f}"


def _jump_up(r: dict) -> bool:
    return (r.get("vel_jump_constrained_mm_s") or 0) > 1.01 * (r.get("vel_jump_mm_s") or 0)


def _rows(run: dict) -> None:
    by: dict[str, list[dict]] = defaultdict(list)
    for r in run["records"]:
        if r["mode"] == "two-sided" and not r.get("error") and r.get("med_constrained_mm") is not None:
            by[r["method"]].append(r)
    print(f"seed={run['meta']['seed']} cases={run['meta']['n_cases']}")
    for m, recs in sorted(by.items()):
        worse = [r for r in recs if r["med_constrained_mm"] > 1.005 * r["med_mm"]]
        be = [r["bone_err_constrained_mm"] for r in recs if r.get("bone_err_constrained_mm") is not None]
        top = max(worse, key=lambda r: r["med_constrained_mm"] / r["med_mm"], default=None)
        print(f"{m}: {len(worse)} of {len(recs)} rows constrained > raw (+0.5 %)"
              + ("" if top is None else
                 f"; largest {top['group']} {top['pattern']} {top['gap_frames']}: "
                 f"{top['med_mm']:.1f} -> {top['med_constrained_mm']:.1f} mm "
                 f"({100 * (top['med_constrained_mm'] / top['med_mm'] - 1):+.1f} %)")
              + (f"; bone err vs target mean {sum(be) / len(be):.2f}, largest row {max(be):.2f} mm"
                 if be else "")
              + f"; velocity jump at the edges against the truth's, pooled: fill "
                f"{_fmt(_pool(recs, 'vel_jump_mm_s'))}, constrained "
                f"{_fmt(_pool(recs, 'vel_jump_constrained_mm_s'))} mm/s; rows where the constrained "
                f"jump is above the fill's by > 1 %: "
                f"{sum(1 for r in recs if _jump_up(r))}")
        for r in sorted(worse, key=lambda r: -r["med_constrained_mm"] / r["med_mm"]):
            print(f"    {r['group']} {r['pattern']} {r['gap_frames']}: {r['med_mm']:.1f} -> "
                  f"{r['med_constrained_mm']:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("edges")
    ap.add_argument("calibrated", nargs="?")
    ap.add_argument("--rows", action="store_true",
                    help="one run: rows whose constrained MED is above the raw fill's")
    args = ap.parse_args()
    if args.rows:
        _rows(json.load(open(args.edges)))
        return
    e = json.load(open(args.edges))
    c = json.load(open(args.calibrated))
    assert e["meta"]["settings"]["constrain_targets"] == "edges"
    assert c["meta"]["settings"]["constrain_targets"] == "calibrated"
    cal = {(r["method"], r["group"], r["pattern"], r["gap_frames"]): r for r in c["records"]
           if r["mode"] == "two-sided"}
    groups: dict[tuple[str, str, str], list[tuple[dict, dict]]] = defaultdict(list)
    for r in e["records"]:
        if r["mode"] != "two-sided" or r.get("error"):
            continue
        k = (r["method"], r["group"], r["pattern"], r["gap_frames"])
        cls = "<15" if r["gap_frames"] < 15 else "15+"
        groups[(r["group"], r["method"], cls)].append((r, cal[k]))
    print(f"seed={e['meta']['seed']} cases={e['meta']['n_cases']}")
    print("| group | method | gaps | MED fill | MED calibrated | MED edges | bone err edges "
          "| vel jump fill | calibrated | edges |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for (g, m, cls), pairs in sorted(groups.items()):
        er = [p[0] for p in pairs]
        cr = [p[1] for p in pairs]

        def f(v: float | None, nd: int = 1) -> str:
            return "-" if v is None else f"{v:.{nd}f}"

        print(f"| {g} | {m} | {cls} | {f(_pool(er, 'med_mm'))} | "
              f"{f(_pool(cr, 'med_constrained_mm'))} | {f(_pool(er, 'med_constrained_mm'))} | "
              f"{f(_pool(er, 'bone_err_constrained_mm'), 2)} | {f(_pool(er, 'vel_jump_mm_s'), 0)} | "
              f"{f(_pool(cr, 'vel_jump_constrained_mm_s'), 0)} | "
              f"{f(_pool(er, 'vel_jump_constrained_mm_s'), 0)} |")


if __name__ == "__main__":
    main()
