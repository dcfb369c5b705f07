"""Online/offline ratio per (group, pattern, gap) row on saved gap draws, in one process.

For every case of each ``--masks`` file (written by ``skelfix bench --save-masks``), cuts the
same window as ``skelfix bench`` (2 s of context each side), fills it two-sided with ``pchip``
(``skelfix.fill``, as the bench's two-sided mode) and replays it through
``skelfix.stream.run_causal`` at ``--lookahead`` (as the bench's causal mode), scores both with the
bench's ``score_gap`` and prints, per draw: rows whose causal MED is above ``--limit`` x the
two-sided MED, the worst row, the median ratio (by gap length) and the geometric mean ratio. The
figures are the bench's (same windows, same scores, MED = mean over a row's gaps of each gap's
mean error), without its other methods and detectors, so several draws and Compensator options
can be compared quickly. ``--json`` keeps every case's two figures.

Run::

    python benchmarks/causal_rows.py --data ../shared/data --masks A.json B.json C.json \\
        [--options '{"backtest": null}'] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from skelfix.bench.data import load
from skelfix.bench.gaps import load_cases
from skelfix.bench.metrics import score_gap
from skelfix.bench.run import case_window
from skelfix.calibrate import bone_lengths
from skelfix.filling import fill
from skelfix.stream import run_causal


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", nargs="+", required=True)
    ap.add_argument("--masks", nargs="+", required=True)
    ap.add_argument("--lookahead", type=int, default=3)
    ap.add_argument("--method", default="pchip")
    ap.add_argument("--options", default="{}", help="Compensator options as JSON")
    ap.add_argument("--limit", type=float, default=1.5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    opts = json.loads(args.options)
    seqs, _ = load(args.data)
    by_id = {s.id: s for s in seqs}
    joints = {s.id: list(s.truth.joints) for s in seqs}
    lengths = {s.id: bone_lengths(s.truth) for s in seqs}
    out = {}
    t0 = time.perf_counter()
    for path in args.masks:
        per = []
        for c in load_cases(path, joints=joints):
            if c.sequence not in by_id:
                continue
            s = by_id[c.sequence]
            _, truth, deleted, m_in = case_window(s, c, 2.0)
            two = fill(m_in, method=args.method, max_gap_s=None)
            live = run_causal(m_in, lookahead=args.lookahead, method=args.method, max_gap_s=None,
                              **opts)
            kw = {"parents": m_in.skeleton.parents, "bone_lengths_m": lengths[s.id]}
            so = score_gap(two.positions, truth, deleted, m_in.time, **kw)
            sc = score_gap(live.positions, truth, deleted, m_in.time, **kw)
            if so.n_filled and sc.n_filled:
                per.append((s.group, c.pattern, c.gap_frames, so.med_mm, sc.med_mm))
        out[Path(path).name] = per
        rows: dict[tuple[str, str, int], list[tuple[float, float]]] = {}
        for g, p, k, o, cc in per:
            rows.setdefault((g, p, k), []).append((o, cc))
        rat = {key: np.mean([x[1] for x in v]) / np.mean([x[0] for x in v]) for key, v in rows.items()}
        bad = sorted(((r, key) for key, r in rat.items() if r > args.limit), reverse=True)
        gaps = sorted({k[2] for k in rat})
        by_gap = " / ".join(f"{np.median([r for kk, r in rat.items() if kk[2] == g]):.2f}" for g in gaps)
        vals = np.array(list(rat.values()))
        print(f"{Path(path).name}: rows above {args.limit}: {len(bad)} of {len(rat)}, worst "
              f"{vals.max():.2f}, median {np.median(vals):.2f} (by gap {by_gap}), geometric mean "
              f"{np.exp(np.log(vals).mean()):.3f}; "
              + ", ".join(f"{k[0]}/{k[1]}/{k[2]} {r:.2f}" for r, k in bad)
              + f"  [{time.perf_counter() - t0:.0f} s]", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out))


if __name__ == "__main__":
    main()
