"""``skelfix.repair`` on takes with many gaps per joint and length, any tracker (issue 10, avg-gate).

The many-gap counterpart of ``skelfix bench`` (one gap per joint and length class there): on every
take found under the data folders (``--skeleton`` keeps one tracker), hides ``--reps`` observed
stretches per joint and length on six joints drawn (seeded) among those with a parent and a child
and observed in at least 80 % of the frames, lengths 4, 8, 15 and 25 frames at 30 Hz (scaled to
the take's rate), each with observed frames on both sides and apart from the others (the hiding of
``constrain_repair.py``); runs :func:`skelfix.repair` as a user would and scores the hidden
stretches against the values they had.

Run::

    python benchmarks/multigap_repair.py DATA_DIR [DATA_DIR ...] [--skeleton kinect_v2] \\
        [--seed 0] [--reps 3] [--method average] [--max-takes 4]

Prints per gap length: spans, spans left unfilled (a hidden stretch that joined a gap of the take
longer than ``max_gap_s``), median and mean error (mm) of the filled ones, median actual/expected
error, share of spans under 2x the expected error, Spearman rank correlation of expected and
actual ("all": the spans with an expected error).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

import skelfix
from skelfix.motion import observed_mask

sys.path.insert(0, str(Path(__file__).resolve().parent))
from constrain_repair import _hide  # noqa: E402

LENGTHS_30HZ = (4, 8, 15, 25)


def _takes(dirs: list[str], skeleton: str | None, limit: int) -> list[skelfix.Motion]:
    out: list[skelfix.Motion] = []
    for d in dirs:
        for f in sorted(Path(d).rglob("*")):
            if not f.is_file() or f.suffix.lower() not in (".gz", ".csv", ".json", ".bvh", ".txt", ".c3d"):
                continue
            try:
                got = skelfix.read(f)
            except (skelfix.SkelfixError, ValueError, OSError):
                continue
            for m in got if isinstance(got, list) else [got]:
                if (skeleton is None or m.skeleton.name == skeleton) and m.n_frames >= 300:
                    out.append(m)
    return out[:limit]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("data", nargs="+")
    ap.add_argument("--skeleton", default=None, help="keep takes of this skeleton only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--method", default=None, help="fill method (default: repair's default)")
    ap.add_argument("--max-takes", type=int, default=4)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    takes = _takes(args.data, args.skeleton, args.max_takes)
    rows: dict[int, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for take in takes:
        obs = observed_mask(take)
        sk = take.skeleton
        mid = [j for j in range(sk.n_joints)
               if sk.parents[j] >= 0 and sk.children[j] and obs[:, j].mean() >= 0.8]
        js = sorted(rng.choice(mid, size=min(6, len(mid)), replace=False).tolist())
        truth = np.asarray(take.positions)
        fps = 1.0 / float(np.median(np.diff(take.time)))
        for m30 in LENGTHS_30HZ:
            m = max(2, int(round(m30 * fps / 30.0)))
            hide = _hide(obs, js, m, args.reps, rng)
            inp = take.replace(positions=np.where(hide[..., None], np.nan, truth))
            kw = {} if args.method is None else {"method": args.method}
            out, rep = skelfix.repair(inp, **kw)
            exp = {(s["joint"], s["start"]): s.get("expected_error_mm") for s in rep.filled}
            x = np.asarray(out.positions)
            for j in js:
                for a, b in skelfix.flags.runs(hide[:, j]):
                    rows[m30]["act"].append(float(np.linalg.norm(x[a:b, j] - truth[a:b, j], axis=1).mean()) * 1e3)
                    e = exp.get((take.joints[j], a))
                    rows[m30]["exp"].append(np.nan if e is None else float(e))
    names = ", ".join(Path(str(t.meta.get("source", "?"))).name for t in takes)
    print(f"takes={len(takes)} ({names}) seed={args.seed} reps={args.reps} "
          f"method={args.method or 'default'}")
    print(f"{'gap@30Hz':>8}{'spans':>6}{'unfilled':>9}{'median':>8}{'mean':>8}{'act/exp':>8}{'<2exp':>7}{'rho':>6}")
    pa: list[float] = []
    pe: list[float] = []
    for m30 in LENGTHS_30HZ:
        act, exp = np.array(rows[m30]["act"]), np.array(rows[m30]["exp"])
        ok = np.isfinite(exp) & (exp > 0)
        pa += act[ok].tolist()
        pe += exp[ok].tolist()
        ratio = act[ok] / exp[ok]
        got = act[np.isfinite(act)]
        print(f"{m30:>8}{act.size:>6}{act.size - got.size:>9}{np.median(got):>8.1f}{got.mean():>8.1f}"
              f"{np.median(ratio):>8.2f}"
              f"{np.mean(ratio < 2):>7.2f}{spearmanr(exp[ok], act[ok]).statistic:>6.2f}")
    a_, e_ = np.array(pa), np.array(pe)
    print(f"{'all':>8}{a_.size:>6}{'':>9}{np.median(a_):>8.1f}{a_.mean():>8.1f}{np.median(a_ / e_):>8.2f}"
          f"{np.mean(a_ / e_ < 2):>7.2f}{spearmanr(e_, a_).statistic:>6.2f}")


if __name__ == "__main__":
    main()
