"""``average``: model averaging over every applicable registered fill method.

After Tits, Tilmanne & Dutoit (2018, "Robust and automatic motion-capture data recovery using soft
skeleton constraints and model averaging"): several gap-filling models are run and each gap takes a
combination weighted by how well each model did on data whose truth is known. Here that data is the
*pseudo-gaps* of :func:`skelfix.filling.auto.pseudo_spans`: stretches of observed data of the same
joints and the same length just before and after the gap, hidden and refilled. A gap with no room
for a same-length pseudo-gap (a long gap in a short take) is scored on the longest shorter one that
fits (down to half its length).

Per gap the weights are ``(best error / error) ** power`` over the candidates whose pseudo-gap error
is within ``prune`` times the best; the others drop out of that gap (and are not even run on it when
the pruning is already decided, see below). Candidates that do not meet the observed samples at the
gap's edges (``pca``, or a name this module does not know) are blended into the observed data: the
combination is shifted, linearly faded across the gap, to meet the edge-continuous candidates' own
combination at the first and last gap frame.

Cost: every candidate makes one call on the pseudo-gaps and one on the real gaps it survived.
Candidates are run in ``candidates`` order (``dsra`` first, so that the pruning has a strong
reference early); a later candidate that loses clearly (``prune``) on a gap's pseudo-gaps is not run
on that gap. Whole-take methods (``pca``, ``kalman``, ``rigid``, ``pattern``, and any other name
not listed as local) are run on windows of ``context_s`` seconds around the gaps that still need
them, in chunks of at most ``chunk_s`` seconds of gaps, so their pose model is fitted once per window
(not once per gap) and a long take costs in proportion to its gaps, not to its length squared.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..flags import runs
from ..skeleton import Skeleton
from . import register
from ._base import FillMethod
from .auto import MARGIN, pseudo_spans

__all__ = ["Average", "CANDIDATES"]

#: the default candidates, in run order; a name that is not registered is skipped (so a method
#: registered later, e.g. a learned motion prior ``"prior"``, joins by being listed here)
CANDIDATES: tuple[str, ...] = ("dsra", "pchip", "spline", "linear", "kalman", "pca", "rigid",
                               "pattern", "prior",
                               "lds")  # fill-dyn: learned pose space + dynamics (filling/lds.py)
#: candidates run on the whole take in one call (cheap, and local by construction)
_LOCAL = frozenset({"dsra", "linear", "pchip", "spline", "static", "dynamic"})
#: candidates whose estimate meets the observed samples at both edges of a gap
_EDGE_MATCHED = frozenset({"dsra", "linear", "pchip", "spline", "static", "dynamic", "kalman",
                           "pattern", "rigid", "gapfill_spline", "gapfill_pattern", "gapfill_rigid", "lds"})
_EXCLUDED = frozenset({"average", "auto"})


def _is_num(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def _fallback_spans(observed: NDArray[np.bool_], j: int, a: int, b: int,
                    csum: NDArray[np.int64]) -> list[tuple[int, int]]:
    """Shorter pseudo-gaps (3/4, then 1/2 of the gap's length) beside a gap that has no same-length one."""
    n = observed.shape[0]
    m = b - a
    for L in sorted({max(3, (3 * m) // 4), max(3, m // 2)}, reverse=True):
        if L >= m:
            continue
        out = []
        for pa in (a - L - MARGIN, b + MARGIN):
            pb = pa + L
            lo, hi = pa - 1, pb + 1
            if lo >= 0 and hi <= n - 1 and csum[hi + 1, j] - csum[lo, j] == hi + 1 - lo:
                out.append((pa, pb))
        if out:
            return out
    return []


def _chunks(rows: NDArray[np.bool_], ctx: int, chunk: int) -> list[tuple[int, int, int, int]]:
    """Windows ``(lo, hi, c0, c1)``: the rows ``c0..c1-1`` to work on, with ``ctx`` frames each side."""
    n = rows.size
    out: list[tuple[int, int, int, int]] = []
    cur: list[int] | None = None
    for a, b in runs(rows):
        if cur is not None and (b - cur[0] <= chunk or a - cur[1] <= 2 * ctx and b - cur[0] <= 2 * chunk):
            cur[1] = b
            continue
        if cur is not None:
            out.append((max(0, cur[0] - ctx), min(n, cur[1] + ctx), cur[0], cur[1]))
        cur = [a, b]
    if cur is not None:
        out.append((max(0, cur[0] - ctx), min(n, cur[1] + ctx), cur[0], cur[1]))
    return out


@register
@dataclass(frozen=True, kw_only=True)
class Average(FillMethod):
    """Per gap, every applicable registered method, weighted by its error on pseudo-gaps beside it.

    Parameters
    ----------
    candidates
        Registered fill method names, in run order (not ``average`` or ``auto``); names that are not
        registered are skipped. The first one that gives an estimate fills a gap that has no room
        for any pseudo-gap.
    power
        Weights ``(best error / error) ** power``.
    prune
        A candidate whose pseudo-gap error exceeds ``prune`` times the best of that gap gets weight 0
        there (and is not run on that gap).
    per
        ``"joint"``: each joint's gap weighs the candidates by its own pseudo-gap errors;
        ``"group"``: by the mean over every joint that lost the same frames (a limb chain).
    context_s
        Seconds of context on each side of the gaps given to a whole-take candidate.
    chunk_s
        Longest stretch (seconds) of gaps handled by one call of a whole-take candidate.
    probe
        Every candidate is scored on the pseudo-gaps of each joint's first ``probe`` gaps; on that
        joint's later gaps only the candidates that came within ``prune`` of the best on at least
        one of them are scored and run (a take with a few gaps per joint scores every candidate
        on every gap).
    """

    name = "average"
    summary = ("model averaging: every registered method scored on pseudo-gaps beside each gap, "
               "error-weighted")
    needs_hierarchy = True

    candidates: tuple[str, ...] = CANDIDATES
    power: float = 4.0
    prune: float = 3.0
    per: Literal["joint", "group"] = "joint"
    context_s: float = 2.0
    chunk_s: float = 10.0
    probe: int = 8

    def validate(self) -> None:
        c = self.candidates
        check_param("average", "candidates", c,
                    isinstance(c, tuple) and len(c) > 0
                    and all(isinstance(x, str) and x not in _EXCLUDED for x in c),
                    "a non-empty tuple of fill method names (not 'average' or 'auto')")
        check_param("average", "power", self.power, _is_num(self.power) and self.power > 0,
                    "a float > 0")
        check_param("average", "prune", self.prune, _is_num(self.prune) and 1 <= self.prune <= 1e6,
                    "a float in [1, 1e6]")
        check_param("average", "per", self.per, self.per in ("joint", "group"), "'joint' or 'group'")
        check_param("average", "context_s", self.context_s,
                    _is_num(self.context_s) and 0 < self.context_s <= 3600, "a float in (0, 3600]")
        check_param("average", "probe", self.probe,
                    isinstance(self.probe, int) and not isinstance(self.probe, bool)
                    and 1 <= self.probe <= 10**6, "an int in 1..1e6")
        check_param("average", "chunk_s", self.chunk_s,
                    _is_num(self.chunk_s) and 0 < self.chunk_s <= 1e6, "a float in (0, 1e6]")

    def available(self) -> list[str]:
        """The candidates that are registered, in run order."""
        from . import methods

        known = methods()
        return [c for c in self.candidates if c in known and c not in _EXCLUDED]

    def _call(self, name: str, pos: NDArray[np.float64], time: NDArray[np.float64],
              want: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        """Estimates of candidate ``name`` for the ``want`` samples of ``pos`` (NaN elsewhere)."""
        from . import get_method

        fm = get_method(name)
        out = np.full(pos.shape, np.nan)
        if not want.any():
            return out
        if name in _LOCAL:
            est = np.asarray(fm.fill_array(np.array(pos, copy=True), time, fillable=want,
                                           skeleton=skeleton), dtype=np.float64)
            out[want] = est[want]
            return out
        dt = float(np.median(np.diff(time))) if time.size > 1 else 1.0
        ctx = max(1, int(round(self.context_s / dt)))
        chunk = max(1, int(round(self.chunk_s / dt)))
        rows = np.asarray(want.any(axis=1), dtype=bool)
        for lo, hi, c0, c1 in _chunks(rows, ctx, chunk):
            sub_want = np.zeros((hi - lo, want.shape[1]), dtype=bool)
            sub_want[c0 - lo:c1 - lo] = want[c0:c1]
            if not sub_want.any():
                continue
            est = np.asarray(fm.fill_array(np.array(pos[lo:hi], copy=True), time[lo:hi],
                                           fillable=sub_want, skeleton=skeleton), dtype=np.float64)
            if est.shape != sub_want.shape + (3,):
                continue
            blk = out[lo:hi]
            blk[sub_want] = est[sub_want]
        return out

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        pos = np.asarray(positions, dtype=np.float64)
        time = np.asarray(time, dtype=np.float64)
        fillable = np.asarray(fillable, dtype=bool)
        out = np.array(pos, copy=True)
        names = self.available()
        if not names or not fillable.any():
            return out
        n, nj = fillable.shape
        obs = ~np.isnan(pos[..., 0])
        gaps_, spans, pmask = pseudo_spans(obs, fillable, 1)
        csum = np.vstack([np.zeros((1, nj), dtype=np.int64), np.cumsum(obs, axis=0)])
        for i, (j, a, b) in enumerate(gaps_):
            if not spans[i]:
                spans[i] = _fallback_spans(obs, j, a, b, csum)
                for pa, pb in spans[i]:
                    pmask[pa:pb, j] = True
        ng, nc = len(gaps_), len(names)
        hid = np.where(pmask[..., None], np.nan, pos)
        err = np.full((ng, nc), np.nan)
        gj = np.array([g[0] for g in gaps_], dtype=np.int64)
        # each gap's rank among its joint's gaps (time order): the first `probe` are the probes
        rank = np.zeros(ng, dtype=np.int64)
        seen: dict[int, int] = {}
        for i, j in enumerate(gj.tolist()):
            rank[i] = seen.get(j, 0)
            seen[j] = rank[i] + 1
        probe = rank < self.probe

        def score(k: int, sel: NDArray[np.bool_]) -> None:
            want = np.zeros_like(pmask)
            for i in np.flatnonzero(sel):
                for pa, pb in spans[i]:
                    want[pa:pb, gj[i]] = True
            if not want.any():
                return
            d = np.linalg.norm(self._call(names[k], hid, time, want, skeleton) - pos, axis=2)
            for i in np.flatnonzero(sel):
                if spans[i]:
                    es = [d[pa:pb, gj[i]] for pa, pb in spans[i]]
                    if all(np.isfinite(e).all() for e in es):
                        err[i, k] = float(np.mean([e.mean() for e in es]))

        def best_of() -> NDArray[np.float64]:
            return np.asarray(np.min(np.where(np.isfinite(err), err, np.inf), axis=1), dtype=np.float64)

        for k in range(nc):                       # every candidate on the probe gaps
            score(k, probe)
        if (~probe).any():                        # later gaps: only candidates a probe kept
            best = best_of()
            close = np.isfinite(err) & (err <= self.prune * best[:, None])
            for k in range(nc):
                keep = np.ones(nj, dtype=bool)
                for j in np.unique(gj[probe]).tolist():
                    mine = probe & (gj == j) & np.isfinite(best)
                    if mine.any():
                        keep[j] = bool(close[mine, k].any())
                score(k, ~probe & keep[gj])
        if self.per == "group":
            groups: dict[tuple[int, int], list[int]] = {}
            for i, (_j, a, b) in enumerate(gaps_):
                groups.setdefault((a, b), []).append(i)
            for idx in groups.values():
                e = err[idx]
                allf = np.isfinite(e).all(axis=0)
                err[np.ix_(np.asarray(idx, dtype=np.int64), np.flatnonzero(allf))] = e[:, allf].mean(axis=0)
        best = best_of()
        real = []
        for k in range(nc):                       # the real gaps where each stays in the running
            want = np.zeros_like(fillable)
            for i, (j, a, b) in enumerate(gaps_):
                e = err[i, k]
                # a gap without any score takes the first candidate
                if (np.isfinite(e) and e <= self.prune * best[i]) or (not np.isfinite(best[i]) and k == 0):
                    want[a:b, j] = True
            real.append(self._call(names[k], pos, time, want, skeleton))
        for i, (j, a, b) in enumerate(gaps_):
            fin = np.array([np.isfinite(real[k][a:b, j]).all() for k in range(nc)])
            e = err[i]
            ok = fin & np.isfinite(e) & (e <= self.prune * np.min(np.where(fin & np.isfinite(e), e, np.inf)))
            if not ok.any():
                if fin.any():
                    out[a:b, j] = real[int(np.flatnonzero(fin)[0])][a:b, j]
                continue
            e0 = max(float(np.min(e[ok])), 1e-12)
            w = np.where(ok, (e0 / np.maximum(np.where(ok, e, 1.0), 1e-12)) ** self.power, 0.0)
            w /= w.sum()
            comb = sum(w[k] * real[k][a:b, j] for k in np.flatnonzero(w > 0))
            comb = np.asarray(comb, dtype=np.float64)
            matched = np.array([names[k] in _EDGE_MATCHED for k in range(nc)])
            if (w[~matched] > 0).any() and (w[matched] > 0).any():
                wm = np.where(matched, w, 0.0)
                wm /= wm.sum()
                ref = np.asarray(sum(wm[k] * real[k][a:b, j] for k in np.flatnonzero(wm > 0)))
                m = b - a
                u = (np.arange(m) / (m - 1))[:, None] if m > 1 else np.zeros((1, 1))
                comb = comb + (1 - u) * (ref[0] - comb[0]) + u * (ref[-1] - comb[-1])
            out[a:b, j] = comb
        return out
