"""Oracle bounds for ``average``: is its shortfall the weighting or the candidates?

``collect``: for every case of each ``--masks`` file (``skelfix bench --save-masks``), cuts the
bench's own window (:func:`skelfix.bench.run.case_window`, 2 s of context each side), runs
``average`` on it as the bench does (every fillable gap of the window, ``max_gap_s=None``) with its
private trace on (its pseudo-gap errors, scores and weights per gap), and runs every candidate on
the same gaps through ``average``'s own candidate call (so each candidate's estimate is the one the
average blends). Keeps, per case, the gap samples, the truth there, every estimate and the trace
(a pickle under a scratch folder, never in the repository).

``report``: per group and pooled, against the best baseline of each row (linear, pchip, spline,
pattern, rigid, pca, kalman; from the same estimates):

- (a) ``average`` as it is (its real output; and its rule replayed on the stored estimates, as a check),
- (b) the best single candidate per case with the truth known (oracle selection),
- (c) the best candidate per row (one candidate for a whole row, truth known),
- (d) the best convex combination per case (oracle weights on the simplex, truth known),
- (e) the candidate ``average``'s own pseudo-gap score ranks first, per gap (selection by pseudo-gaps),
- plus the rules given with ``--rule`` (weights from the pseudo-gaps only, see ``RULES``).

MED as the bench: per case the mean error over its deleted samples, per row the mean over cases.

Run::

    python benchmarks/average_oracle.py collect --data ../shared/data --masks masks_A.json \\
        --patterns joint,chain --out A.pkl
    python benchmarks/average_oracle.py report A.pkl [B.pkl ...] [--rows] [--rule NAME ...]
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

BASELINES = ("linear", "pchip", "spline", "pattern", "rigid", "pca", "kalman")


# ---------------------------------------------------------------- collect

def collect(args: argparse.Namespace) -> None:
    from skelfix.bench.data import load
    from skelfix.bench.gaps import load_cases
    from skelfix.bench.run import case_window
    from skelfix.filling import fillable_mask
    from skelfix.filling.average import Average

    seqs, _ = load(args.data)
    by_id = {s.id: s for s in seqs}
    joints = {s.id: list(s.truth.joints) for s in seqs}
    pats = set(args.patterns.split(",")) if args.patterns else None
    gaps_w = {int(x) for x in args.gaps.split(",")} if args.gaps else None
    out: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    cases = [c for c in load_cases(args.masks, joints=joints)
             if c.sequence in by_id and (pats is None or c.pattern in pats)
             and (gaps_w is None or c.gap_frames in gaps_w)]
    if args.groups:
        grp = set(args.groups.split(","))
        cases = [c for c in cases if by_id[c.sequence].group in grp]
    for i, c in enumerate(cases):
        s = by_id[c.sequence]
        _, truth, deleted, m_in = case_window(s, c, 2.0)
        pos = np.asarray(m_in.positions, dtype=np.float64)
        fillable = fillable_mask(pos, m_in.time, max_gap_s=None)
        avg = Average(**json.loads(args.params))
        avg.__dict__["_want_trace"] = True
        res = avg.fill_array(np.array(pos, copy=True), m_in.time, fillable=fillable,
                             skeleton=m_in.skeleton)
        tr = avg.__dict__.get("_trace")
        if tr is None:
            continue
        # the gaps of the window that hold deleted samples
        sel = [gi for gi, (j, a, b) in enumerate(tr["gaps"]) if deleted[a:b, j].any()]
        if not sel:
            continue
        g_a = np.array([tr["gaps"][gi][1] for gi in sel], dtype=np.int64)
        g_b = np.array([tr["gaps"][gi][2] for gi in sel], dtype=np.int64)
        g_j = np.array([tr["gaps"][gi][0] for gi in sel], dtype=np.int64)
        g_id = np.repeat(np.arange(len(sel)), g_b - g_a)
        g_rows = np.concatenate([np.arange(a, b) for a, b in zip(g_a, g_b, strict=True)])
        g_cols = g_j[g_id]
        want = np.zeros_like(fillable)
        want[g_rows, g_cols] = True
        names = tr["names"]
        est = np.stack([avg._call(nm, pos, m_in.time, want, m_in.skeleton)[g_rows, g_cols]
                        for nm in names])
        sp_sel = np.isin(tr["sp_gap"], sel)
        remap = {gi: k for k, gi in enumerate(sel)}
        on_s = sp_sel[tr["s_span"]]
        sp_new = np.cumsum(sp_sel) - 1                 # pseudo-gap index among the kept ones
        out.append(dict(
            pest=tr["pest"][:, on_s], ptruth=pos[tr["s_rows"][on_s], tr["s_cols"][on_s]],
            p_span=sp_new[tr["s_span"][on_s]],
            group=s.group, pattern=c.pattern, gap_frames=c.gap_frames, sequence=c.sequence,
            start=c.start, names=names, g_a=g_a, g_b=g_b, g_id=g_id, g_rows=g_rows, g_cols=g_cols,
            truth=truth[g_rows, g_cols], deleted=deleted[g_rows, g_cols], avg=res[g_rows, g_cols],
            est=est,
            err=tr["err"][sel], tried=tr["tried"][sel], sc=tr["sc"][sel], w=tr["w"][sel],
            fin=tr["fin"][sel], matched=tr["matched"], n_own=tr["n_own"][sel],
            allowed=tr["allowed"][sel],
            serr=tr["serr"][sp_sel], sp_px=tr.get("sp_px", np.zeros(sp_sel.size, dtype=bool))[sp_sel],
            sp_gap=np.array([remap[int(g)] for g in tr["sp_gap"][sp_sel]], dtype=np.int64),
            sp_off=np.where(tr["sp_a"][sp_sel] < g_a[[remap[int(g)] for g in tr["sp_gap"][sp_sel]]],
                            -1, 1),
        ))
        if args.progress and (i + 1) % 20 == 0:
            print(f"{i + 1}/{len(cases)} cases [{time.perf_counter() - t0:.0f} s]", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(args.out).with_suffix(".tmp")
    with open(tmp, "wb") as f:
        pickle.dump(out, f)
    tmp.replace(args.out)
    print(f"{len(out)} cases -> {args.out} [{time.perf_counter() - t0:.0f} s]")


# ---------------------------------------------------------------- rules

def _med(fill: np.ndarray, c: dict[str, Any]) -> float:
    d = c["deleted"]
    if not d.any() or not np.isfinite(fill[d]).all():
        return float("nan")             # as benchmarks/average_summary.py: a fill must fill every sample
    return float(np.linalg.norm(fill[d] - c["truth"][d], axis=1).mean() * 1000.0)


def _replay(c: dict[str, Any], w: np.ndarray) -> np.ndarray:
    """``average``'s blend (:func:`skelfix.filling.average._blend`) with the weights ``w``."""
    from skelfix.filling.average import _blend

    done = w.sum(axis=1) > 0
    est = np.nan_to_num(c["est"])
    return _blend(w, done, est, c["g_a"] - c["g_a"], c["g_b"] - c["g_a"],
                  _local_rows(c), c["g_id"], c["matched"])


def _local_rows(c: dict[str, Any]) -> np.ndarray:
    # rows relative to each gap's start, with g_a shifted to 0 (the blend only uses g_rows - g_a)
    return c["g_rows"] - c["g_a"][c["g_id"]]


def _fin(c: dict[str, Any]) -> np.ndarray:
    """``(n_gaps, nc)`` candidates with a finite estimate of the whole gap."""
    ok = np.isfinite(c["est"]).all(axis=2)          # (nc, samples)
    ng = c["g_a"].size
    return np.stack([np.bincount(c["g_id"], weights=~ok[k], minlength=ng) == 0
                     for k in range(ok.shape[0])], axis=1)


def _select(c: dict[str, Any], score: np.ndarray) -> np.ndarray:
    """One-hot weights on each gap's lowest finite ``score`` among candidates with estimates."""
    s = np.where(_fin(c) & np.isfinite(score), score, np.inf)
    w = np.zeros_like(s)
    ok = np.isfinite(s).any(axis=1)
    w[np.flatnonzero(ok), np.argmin(s[ok], axis=1)] = 1.0
    w[~ok] = c["w"][~ok]
    return w


def _power_weights(c: dict[str, Any], score: np.ndarray, power: float, prune: float = 3.0
                   ) -> np.ndarray:
    from skelfix.filling.average import _weights

    fin = _fin(c) & np.isfinite(score)
    w, done = _weights(score, fin, prune, power)
    w[~done] = c["w"][~done]
    return w


def _per_sp(c: dict[str, Any]) -> np.ndarray:
    """``(n_gaps, max pseudo-gaps, nc)`` the pseudo-gap errors, NaN padded."""
    ng, nc = c["err"].shape
    k = np.bincount(c["sp_gap"], minlength=ng)
    m = max(1, int(k.max()) if k.size else 1)
    out = np.full((ng, m, nc), np.nan)
    pos = np.zeros(ng, dtype=np.int64)
    for r, g in enumerate(c["sp_gap"].tolist()):
        out[g, pos[g]] = c["serr"][r]
        pos[g] += 1
    return out


def rule_weights(name: str, c: dict[str, Any]) -> np.ndarray:
    """Weights of a rule that uses the pseudo-gaps only (never the truth)."""
    err = np.where(c["allowed"], c["err"], np.nan)
    if name == "avg":
        return c["w"]
    if name == "sel_sc":                     # (e): average's pooled score, its first
        return _select(c, c["sc"])
    if name == "sel_err":                    # the mean pseudo-gap error, its first
        return _select(c, err)
    if name.startswith("pow"):               # (best/err)**p on the mean pseudo-gap error, prune 3
        p, _, pr = name[3:].partition("p")   # "pow4p1.5": power 4, prune 1.5
        return _power_weights(c, err, float(p), float(pr) if pr else 3.0)
    if name.startswith("scp"):               # average's own scores, another prune: "scp2"
        return _power_weights(c, c["sc"], 4.0, float(name[3:]))
    if name.startswith("maxp"):              # (best/worst-side err)**p: the worse of the two sides
        sp = _per_sp(c)
        with np.errstate(all="ignore"):
            e = np.nanmax(sp, axis=1)
        return _power_weights(c, np.where(c["allowed"], e, np.nan), float(name[4:]))
    if name.startswith("geo"):               # geometric mean over the pseudo-gaps
        sp = _per_sp(c)
        with np.errstate(all="ignore"):
            e = np.exp(np.nanmean(np.log(np.maximum(sp, 1e-9)), axis=1))
        return _power_weights(c, np.where(c["allowed"], e, np.nan), float(name[3:]))
    if name == "loop":                       # the power by leave-one-out over the case's pseudo-gaps
        return _loo_power(c, (1.0, 2.0, 4.0, 8.0, 16.0), per_gap=False)
    if name == "loopg":                      # the same per gap
        return _loo_power(c, (1.0, 2.0, 4.0, 8.0, 16.0), per_gap=True)
    if name == "stack":                      # simplex weights fitted on the pseudo-gaps (MED)
        return _stack(c, sq=False)
    if name == "stacksq":                    # the same, least squares
        return _stack(c, sq=True)
    if name.startswith("mix"):               # half stack, half (best/err)**p
        return 0.5 * _stack(c, sq=False) + 0.5 * rule_weights("pow" + name[3:], c)
    raise ValueError(f"unknown rule {name!r}")


def _span_layout(c: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pseudo-gap sample its row relative to its span's start; per span its start (0) and length."""
    ps = c["p_span"]
    ns = c["sp_gap"].size
    ln = np.bincount(ps, minlength=ns)
    first = np.concatenate([[0], np.cumsum(ln)[:-1]])
    return np.arange(ps.size) - first[ps], np.zeros(ns, dtype=np.int64), ln.astype(np.int64)


def _loo_power(c: dict[str, Any], powers: tuple[float, ...], per_gap: bool) -> np.ndarray:
    """The power chosen by leave-one-out on the pseudo-gaps: each pseudo-gap filled with the
    weights its gap's *other* pseudo-gaps give at that power; the power with the lowest summed
    log error over the case's (or the gap's) pseudo-gaps; then the gap's weights at that power."""
    from skelfix.filling.average import _blend, _weights

    ns = c["sp_gap"].size
    if not ns:
        return c["w"]
    rows, sa, sb = _span_layout(c)
    g = c["sp_gap"]
    n_sp = np.bincount(g, minlength=c["g_a"].size)
    serr = np.where(c["allowed"][g], c["serr"], np.nan)
    tot = np.zeros((c["g_a"].size, serr.shape[1]))
    np.add.at(tot, g, np.nan_to_num(serr, nan=0.0))
    bad = np.zeros_like(tot)
    np.add.at(bad, g, ~np.isfinite(serr))
    n_o = n_sp[g] - 1
    e_loo = np.where((n_o[:, None] > 0) & (bad[g] - ~np.isfinite(serr) == 0),
                     (tot[g] - np.nan_to_num(serr, nan=0.0)) / np.maximum(n_o, 1)[:, None], np.nan)
    ok_p = np.isfinite(c["pest"]).all(axis=2)                     # (nc, samples)
    pfin = np.stack([np.bincount(c["p_span"], weights=~ok_p[k], minlength=ns) == 0
                     for k in range(ok_p.shape[0])], axis=1)
    pest = np.nan_to_num(c["pest"])
    loss = []
    for p in powers:
        w, done = _weights(e_loo, pfin & np.isfinite(e_loo), 3.0, p)
        comb = _blend(w, done, pest, sa, sb, rows, c["p_span"], c["matched"])
        d = np.linalg.norm(comb - c["ptruth"], axis=1)
        e = np.bincount(c["p_span"], weights=d, minlength=ns) / np.maximum(sb, 1)
        lg = np.where(done & (e > 0), np.log(np.maximum(e, 1e-9)), np.nan)
        loss.append(lg)
    L = np.array(loss)                                            # (n_powers, ns)
    err = np.where(c["allowed"], c["err"], np.nan)
    w_out = np.array(c["w"], copy=True)
    for gi in range(c["g_a"].size):
        on = (g == gi) if per_gap else np.ones(ns, dtype=bool)
        Lg = L[:, on]
        good = np.isfinite(Lg).all(axis=0)
        p = 4.0 if not good.any() else powers[int(np.argmin(Lg[:, good].sum(axis=1)))]
        w1 = _power_weights(c, err, p)
        w_out[gi] = w1[gi]
    return w_out


def _stack(c: dict[str, Any], sq: bool) -> np.ndarray:
    """Per gap the simplex weights that minimise the combination's error on its own pseudo-gaps
    (their samples pooled), over the candidates allowed there with an estimate of every sample."""
    from scipy.optimize import minimize

    ng, nc = c["err"].shape
    w_out = np.array(c["w"], copy=True)
    span_gap = c["sp_gap"]
    for g in range(ng):
        on = np.isin(c["p_span"], np.flatnonzero(span_gap == g))
        if not on.any():
            continue
        P = c["pest"][:, on]
        ok = np.isfinite(P).all(axis=(1, 2)) & c["allowed"][g] & _fin(c)[g]
        if ok.sum() < 2:
            continue
        E, T = P[ok], c["ptruth"][on]
        k = E.shape[0]

        def f(w: np.ndarray, E: np.ndarray = E, T: np.ndarray = T) -> float:
            r = np.linalg.norm(np.tensordot(w, E, axes=1) - T, axis=1)
            return float((r ** 2).mean() if sq else r.mean())

        errs = [f(np.eye(k)[i]) for i in range(k)]
        x0 = np.eye(k)[int(np.argmin(errs))] * 0.9 + 0.1 / k
        r = minimize(f, x0, method="SLSQP", bounds=[(0, 1)] * k,
                     constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1}],
                     options={"maxiter": 100, "ftol": 1e-12})
        x = np.clip(r.x, 0, None)
        x = x / x.sum() if x.sum() > 0 else np.eye(k)[int(np.argmin(errs))]
        if f(x) > min(errs):
            x = np.eye(k)[int(np.argmin(errs))]
        w = np.zeros(nc)
        w[np.flatnonzero(ok)] = x
        w_out[g] = w
    return w_out


RULES = ("avg", "sel_sc", "sel_err", "pow1", "pow2", "pow4", "pow8", "maxp4", "geo4", "stack",
         "stacksq", "mix4")


def _oracle_convex(c: dict[str, Any]) -> float:
    from scipy.optimize import minimize

    fin = _fin(c).all(axis=0)
    d = c["deleted"]
    E = c["est"][fin][:, d]                  # (k, S, 3)
    T = c["truth"][d]
    k = E.shape[0]
    if k == 0:
        return float("nan")
    if k == 1:
        return float(np.linalg.norm(E[0] - T, axis=1).mean() * 1000)

    def f(w: np.ndarray) -> float:
        return float(np.linalg.norm(np.tensordot(w, E, axes=1) - T, axis=1).mean())

    errs = [f(np.eye(k)[i]) for i in range(k)]
    x0 = np.eye(k)[int(np.argmin(errs))] * 0.9 + 0.1 / k
    r = minimize(f, x0, method="SLSQP", bounds=[(0, 1)] * k,
                 constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1}],
                 options={"maxiter": 200, "ftol": 1e-10})
    best = min(min(errs), f(np.clip(r.x, 0, None) / max(np.clip(r.x, 0, None).sum(), 1e-12)))
    return best * 1000


# ---------------------------------------------------------------- report

def report(args: argparse.Namespace) -> None:
    cases: list[dict[str, Any]] = []
    for p in args.pkl:
        with open(p, "rb") as f:
            got = pickle.load(f)
        for c in got:
            c["draw"] = Path(p).stem
        cases += got
    rules = list(args.rule or [])
    cols = ["avg_real", "avg_replay", "b_oracle_sel", "c_row_best", "d_oracle_convex",
            "e_sel_pseudo", *[f"r:{r}" for r in rules]]
    draws = sorted({c["draw"] for c in cases})
    for draw in draws:
        rows: dict[tuple[str, str, int], list[dict[str, float]]] = defaultdict(list)
        for c in (x for x in cases if x["draw"] == draw):
            names = c["names"]
            per_cand = {nm: _med(c["est"][k], c) for k, nm in enumerate(names)}
            fin = {nm: v for nm, v in per_cand.items() if np.isfinite(v)}
            rec = {f"cand:{nm}": v for nm, v in per_cand.items()}
            rec["avg_real"] = _med(c["avg"], c)
            rec["avg_replay"] = _med(_replay(c, c["w"]), c)
            rec["b_oracle_sel"] = min(fin.values()) if fin else float("nan")
            rec["d_oracle_convex"] = _oracle_convex(c) if args.convex else float("nan")
            rec["e_sel_pseudo"] = _med(_replay(c, _select(c, c["sc"])), c)
            for r in rules:
                rec[f"r:{r}"] = _med(_replay(c, rule_weights(r, c)), c)
            rows[(c["group"], c["pattern"], c["gap_frames"])].append(rec)
        print(f"\n## {draw}: ratio to the best baseline of each row ({', '.join(BASELINES)})\n")
        print("| group | figure | " + " | ".join(cols) + " |")
        print("|---|---|" + "---:|" * len(cols))
        lines = []
        for g in sorted({k[0] for k in rows}):
            over = dict.fromkeys(cols, 0)
            pool = {col: {"s": [0.0, 0.0], "l": [0.0, 0.0]} for col in cols}
            n_rows = 0
            for k in sorted(k for k in rows if k[0] == g):
                recs = rows[k]
                mean = {key: float(np.mean([r[key] for r in recs])) for key in recs[0]}
                base = {b: mean[f"cand:{b}"] for b in BASELINES
                        if f"cand:{b}" in mean and np.isfinite(mean[f"cand:{b}"])}
                cands = {key[5:]: v for key, v in mean.items() if key.startswith("cand:") and np.isfinite(v)}
                mean["c_row_best"] = min(cands.values())
                bb = min(base, key=base.__getitem__)
                n_rows += 1
                band = "s" if 3 <= k[2] <= 6 else "l" if k[2] >= 15 else None
                for col in cols:
                    ratio = mean[col] / base[bb]
                    over[col] += ratio > 1.0 + 1e-9
                    if band:
                        pool[col][band][0] += mean[col] * len(recs)
                        pool[col][band][1] += base[bb] * len(recs)
                lines.append(f"| {g} {k[1]} {k[2]} (n={len(recs)}) | {bb} {base[bb]:.1f} mm | "
                             + " | ".join(f"{mean[col] / base[bb]:.2f}" for col in cols)
                             + f" | best cand {min(cands, key=cands.__getitem__)} |")
            print(f"| {g} | rows > 1.00 of {n_rows} | " + " | ".join(str(over[c]) for c in cols) + " |")
            for band, lab in (("s", "3-6 pooled"), ("l", "15+ pooled")):
                print(f"| {g} | {lab} | " + " | ".join(
                    f"{pool[c][band][0] / pool[c][band][1]:.2f}" if pool[c][band][1] else "-"
                    for c in cols) + " |")
        if args.rows:
            print()
            print("\n".join(lines))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("--data", nargs="+", required=True)
    c.add_argument("--masks", required=True)
    c.add_argument("--patterns", default=None)
    c.add_argument("--groups", default=None)
    c.add_argument("--gaps", default=None)
    c.add_argument("--out", required=True)
    c.add_argument("--progress", action="store_true")
    c.add_argument("--params", default="{}", help="Average's parameters as JSON")
    r = sub.add_parser("report")
    r.add_argument("pkl", nargs="+")
    r.add_argument("--rows", action="store_true")
    r.add_argument("--rule", action="append", default=None, help=f"one of {RULES}")
    r.add_argument("--convex", action="store_true", help="(d): the oracle convex weights (slow)")
    args = ap.parse_args()
    collect(args) if args.cmd == "collect" else report(args)


if __name__ == "__main__":
    main()
