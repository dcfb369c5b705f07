"""``average``: model averaging over every applicable registered fill method.

After Tits, Tilmanne & Dutoit (2018, "Robust and automatic motion-capture data recovery using soft
skeleton constraints and model averaging"): several gap-filling models are run and each gap takes a
combination weighted by how well each model did on data whose truth is known. Here that data is the
*pseudo-gaps* of :func:`skelfix.filling.auto.pseudo_spans`: stretches of observed data of the same
joints and the same length just before and after the gap, hidden and refilled. A gap with no room
for a same-length pseudo-gap (a long gap in a short take) is scored on the longest shorter one that
fits (down to half its length).

Evidence is pooled per *class*: a joint and a gap-length band (1-2, 3-5, 6-11, 12-23, 24-47, 48+
frames). Each class has up to ``probe`` *probe* gaps, spread evenly over its gaps; every candidate
is scored on their pseudo-gaps, and the class keeps the ``keep`` candidates whose score there (the
geometric mean over the probes of each candidate's error relative to the best of that probe) is
best and within ``prune`` times the best. A gap's score for a candidate is the geometric mean of its
own relative pseudo-gap error (weighted by its number of pseudo-gaps) and its class's score
(weighted ``pool``); its weights are ``(best score / score) ** power`` over the candidates within
``prune`` of its best. A candidate scored on the probes only has no error of its own beside the
class's other gaps: there it weighs by its class score alone (missing evidence is not a failure),
and the local candidates' own errors there, relative to the best *local* candidate, are shifted by
the class's mean ratio of the best candidate to the best local one on the probes, so that every
score is relative to the best of all candidates (:func:`gap_log_scores`). With one gap per class
(a bench case) this is the per-gap rule ``(best error / error) ** power`` of the first version.
Candidates that do not meet the observed samples at the gap's edges (``pca``, or a name this
module does not know) are blended into the observed data: the combination is shifted, linearly
faded across the gap, toward the edge-continuous candidates' own combination at the first and
last gap frame, by those candidates' share of the gap's weight (a combination that is mostly
``pca`` keeps ``pca``'s shape; one that is all edge-continuous meets them; the first version
shifted all the way, pinning a ``pca`` fill with 97 % of the weight onto candidates with 3 %).

Cost: the local candidates (``dsra``, the interpolants) are scored on every gap's own pseudo-gaps in
one call each; every other candidate only on the class probes (so its scoring cost is bounded per
class, not per gap), and on the class's other gaps it weighs by its class score. Gaps of at most
``short_frames`` frames (default 0: none) use the local candidates alone, and the pose-space
candidates (``kalman``, ``pca``: their cost grows with the frames of context) skip gaps shorter
than ``pose_frames``. Each
candidate then makes one call on the real gaps where it is still in the running. Whole-take methods
are run on windows of ``context_s`` seconds around the gaps that need them, in chunks of at most
``chunk_s`` seconds of gaps (once on the whole take when the windows would cover half of it; the
learned ``prior``, whose cost is per call, always so), so a long take costs in proportion to its
gaps, not to its length squared.

Evidence beyond one pseudo-gap a side (both off by default, see the class's parameters):
``per_side`` pseudo-gaps a side, and ``proxy``: a neighbouring joint hidden at the gap's own
frames. ``benchmarks/average_oracle.py`` measures what the weights leave on the table (oracle
bounds: the best candidate, the best convex combination per case with the truth known).

Expected error: each call also combines the candidates' estimates of every pseudo-gap (those the
scoring made) into the average's own fill of it, weighed by the gap's rule with that pseudo-gap
left out of the evidence (a candidate scored on the probes only weighs there by its class score,
as on the real gap, and is run on the pseudo-gaps where it is in the running), and keeps it for
:meth:`Average.pseudo_fills`; the repair's expected-error pass takes it instead of running the
average once more (:class:`PseudoFills`).
"""

from __future__ import annotations

import hashlib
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
from .auto import fallback_spans as _fallback_spans

__all__ = ["Average", "CANDIDATES", "PseudoFills"]

#: the default candidates, in run order; a name that is not registered is skipped (so a method
#: registered later, e.g. a learned motion prior ``"prior"``, joins by being listed here).
#: ``"lds"`` (filling/lds.py) is not in the default: with it the 10-minute walk costs 67.7 s of CPU
#: against 11.6-12.9 s without (dsra 2.5-3.0 s, same run, one core) for 1-3 % on long gaps (draw A);
#: pass ``candidates=(*CANDIDATES, "lds")`` to use it
CANDIDATES: tuple[str, ...] = ("dsra", "pchip", "spline", "linear", "kalman", "pca", "rigid",
                               "pattern", "prior")
#: candidates run on the whole take in one call (cheap, and local by construction)
_LOCAL = frozenset({"dsra", "linear", "pchip", "spline", "static", "dynamic"})
#: candidates run on the whole take in one call although they are not local: their cost is mostly
#: per call (the learned prior adapts to the take's statistics from a bounded sample of frames)
_TAKE = frozenset({"prior"})
#: a whole-take candidate whose windows would cover at least this share of the take is run once
#: on the whole take instead (fewer calls, one pose model)
_WHOLE_SHARE = 0.5
#: pose-space candidates: their cost grows with the frames of context, not with the gaps
_POSE = frozenset({"kalman", "pca"})
#: candidates whose estimate meets the observed samples at both edges of a gap
_EDGE_MATCHED = frozenset({"dsra", "linear", "pchip", "spline", "static", "dynamic", "kalman",
                           "pattern", "rigid", "gapfill_spline", "gapfill_pattern", "gapfill_rigid", "lds"})
_EXCLUDED = frozenset({"average", "auto"})


def _is_num(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def _flat_samples(a: NDArray[np.int64], b: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The rows ``a[i] .. b[i]-1`` of every span ``i``, concatenated, and the span of each row."""
    length = b - a
    sid = np.repeat(np.arange(a.size, dtype=np.int64), length)
    rows = np.arange(sid.size, dtype=np.int64) - np.repeat(np.cumsum(length) - length, length) + a[sid]
    return rows.astype(np.int64), sid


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


#: a candidate that cannot fill a pseudo-gap scores as this many times the best on it
_FAIL_RATIO = 1e3


def class_of(joint: NDArray[np.int64], length: NDArray[np.int64], /) -> NDArray[np.int64]:
    """Each gap's class: its joint and its length band (1-2, 3-5, 6-11, 12-23, 24-47, 48+ frames),
    numbered 0.. in order of first appearance-free ``np.unique`` order."""
    band = np.clip(np.floor(np.log2(np.maximum(length, 1) / 1.5)), 0, 5).astype(np.int64)
    return np.unique(joint * 6 + band, return_inverse=True)[1].astype(np.int64).reshape(-1)


def probe_gaps(cls: NDArray[np.int64], has: NDArray[np.bool_], per_class: int, /) -> NDArray[np.bool_]:
    """Up to ``per_class`` gaps of each class that have pseudo-gaps, spread evenly over the class's
    gaps (in the given order: time order within a joint)."""
    out = np.zeros(cls.size, dtype=bool)
    for c in np.unique(cls).tolist():
        idx = np.flatnonzero((cls == c) & has)
        if idx.size:
            pick = np.unique(np.round(np.linspace(0, idx.size - 1, min(per_class, idx.size))).astype(np.int64))
            out[idx[pick]] = True
    return out


def _log_ratios(err: NDArray[np.float64], tried: NDArray[np.bool_] | None = None, /) -> NDArray[np.float64]:
    """``log(err / best of the gap)`` per gap and candidate; a candidate without an error on a gap
    where another has one scores :data:`_FAIL_RATIO` if it was ``tried`` there (run and failed;
    ``None``: every candidate was), NaN if not (no evidence); rows without any error are NaN."""
    fin = np.isfinite(err)
    best = np.min(np.where(fin, err, np.inf), axis=1, keepdims=True)
    anyf = fin.any(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        lr = np.log(np.maximum(np.where(fin, err, 1.0), 1e-12) / np.maximum(np.where(anyf, best, 1.0), 1e-12))
    fail = np.log(_FAIL_RATIO) if tried is None else np.where(tried, np.log(_FAIL_RATIO), np.nan)
    lr = np.where(fin, np.maximum(lr, 0.0), fail)
    return np.where(anyf, lr, np.nan)


def _row_terms(err: NDArray[np.float64], tried: NDArray[np.bool_], local: NDArray[np.bool_],
               complete: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per gap (row) the log ratios of :func:`_log_ratios` and, on a ``complete`` row (every
    candidate in the running was scored there), ``log(best / best local candidate)`` (<= 0; NaN
    where either is missing or the row is not complete)."""
    lr = _log_ratios(err, tried)
    fin = np.isfinite(err)
    best = np.min(np.where(fin, err, np.inf), axis=1)
    best_loc = np.min(np.where(fin & local[None, :], err, np.inf), axis=1)
    ok = complete & np.isfinite(best) & np.isfinite(best_loc)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.log(np.maximum(np.where(ok, best, 1.0), 1e-12) / np.maximum(np.where(ok, best_loc, 1.0), 1e-12))
    return lr, np.where(ok, d, np.nan)


def _class_sums(lr: NDArray[np.float64], d: NDArray[np.float64], complete: NDArray[np.bool_],
                cls: NDArray[np.int64], sel: NDArray[np.bool_], ncls: int
                ) -> tuple[NDArray[np.float64], ...]:
    """Per class the sums :func:`_class_logs` needs: of the log ratios and their count, the count on
    rows that are not complete, and the sum and count of the rows' ``d``."""
    nc = lr.shape[1]
    ok = sel[:, None] & np.isfinite(lr)
    S, N, Nn = np.zeros((ncls, nc)), np.zeros((ncls, nc)), np.zeros((ncls, nc))
    np.add.at(S, cls, np.where(ok, lr, 0.0))
    np.add.at(N, cls, ok.astype(np.float64))
    np.add.at(Nn, cls, (ok & ~complete[:, None]).astype(np.float64))
    okd = sel & np.isfinite(d)
    D, ND = np.zeros(ncls), np.zeros(ncls)
    np.add.at(D, cls, np.where(okd, d, 0.0))
    np.add.at(ND, cls, okd.astype(np.float64))
    return S, N, Nn, D, ND


def _class_logs(S: NDArray[np.float64], N: NDArray[np.float64], Nn: NDArray[np.float64],
                D: NDArray[np.float64], ND: NDArray[np.float64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The class's ``log r`` (the mean over its complete rows of ``log(best / best local)``; 0
    without one) and its log score per candidate: the mean of its log ratios, those of the rows
    that are not complete (relative to the best local candidate there) shifted by ``-log r`` into
    the complete rows' currency (relative to the best of every candidate); NaN without any."""
    with np.errstate(invalid="ignore", divide="ignore"):
        logr = np.where(ND > 0, D / np.maximum(ND, 1.0), 0.0)
        clog = np.where(N > 0, (S - Nn * logr[..., None]) / np.maximum(N, 1.0), np.nan)
    return logr, clog


def gap_log_scores(err: NDArray[np.float64], tried: NDArray[np.bool_], cls: NDArray[np.int64],
                   sel: NDArray[np.bool_], local: NDArray[np.bool_], complete: NDArray[np.bool_],
                   /) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each gap's own log score per candidate and each class's, in one currency.

    ``err`` ``(n_gaps, n_candidates)`` pseudo-gap errors, ``tried`` where a candidate was scored
    (a tried candidate without an error failed: :data:`_FAIL_RATIO`; one not tried has no
    evidence there, NaN, never a failure), ``local`` the candidates scored on every gap,
    ``complete`` the gaps where every candidate in the running was tried (a class's probes).
    On a complete gap a candidate's log score is ``log(err / best)``; on another (only the local
    candidates tried) it is ``log(err / best local) - log r``, ``log r`` the class's mean of
    ``log(best / best local)`` over its complete ``sel`` gaps: the local candidates' scores there
    are put on the scale of the best of *every* candidate, so that a candidate scored on the
    probes alone (its class score) is weighed against them fairly. Returns the gaps' log scores
    ``(n_gaps, n_candidates)`` and the classes' ``(n_classes, n_candidates)`` (the mean over the
    class's ``sel`` gaps where the candidate was tried).
    """
    ncls = int(cls.max()) + 1 if cls.size else 0
    lr, d = _row_terms(err, tried, local, complete)
    logr, clog = _class_logs(*_class_sums(lr, d, complete, cls, sel, ncls))
    own = lr - np.where(complete, 0.0, logr[cls])[:, None]
    return own, clog


def _pool_logs(own: NDArray[np.float64], cls_log: NDArray[np.float64], n_own: NDArray[np.int64],
               pool: float) -> NDArray[np.float64]:
    """The log of :func:`pooled_scores` from log scores: the mean of a gap's own (weight
    ``n_own``) and its class's (weight ``pool``), either alone where the other is missing."""
    wo = np.where(np.isfinite(own), n_own[:, None].astype(np.float64), 0.0)
    wc = np.where(np.isfinite(cls_log), float(pool), 0.0)
    tot = wo + wc
    with np.errstate(invalid="ignore", divide="ignore"):
        v = (wo * np.nan_to_num(own) + wc * np.nan_to_num(cls_log)) / tot
    return np.where(tot > 0, v, np.nan)


def _complete_sums(err: NDArray[np.float64], cls: NDArray[np.int64], sel: NDArray[np.bool_]
                   ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
    """The log ratios of ``err``, which selected rows score every candidate, and per class their
    sum and count (the sums of :func:`class_scores` and of its leave-one-out form)."""
    lr = _log_ratios(err)
    ncls = int(cls.max()) + 1 if cls.size else 0
    ok = sel & np.isfinite(lr).all(axis=1)
    tot = np.zeros((ncls, err.shape[1]))
    cnt = np.zeros(ncls)
    np.add.at(tot, cls[ok], lr[ok])
    np.add.at(cnt, cls[ok], 1.0)
    return lr, ok, tot, cnt


def class_scores(err: NDArray[np.float64], cls: NDArray[np.int64], sel: NDArray[np.bool_],
                 /) -> NDArray[np.float64]:
    """``(n_classes, n_candidates)``: per class the geometric mean, over its ``sel`` gaps, of each
    candidate's pseudo-gap error relative to the best candidate of that gap (1 = best on every
    gap); NaN for a class without a scored gap. Scale-free, so a gap of fast motion does not
    outweigh the others."""
    lr, ok, tot, cnt = _complete_sums(err, cls, sel)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt[:, None] > 0, np.exp(tot / np.maximum(cnt, 1.0)[:, None]), np.nan)


def keep_best(scores: NDArray[np.float64], prune: float, keep: int, /) -> NDArray[np.bool_]:
    """Per class (row) the candidates within ``prune`` times the best score, at most ``keep`` of
    them (the best first); a class without scores keeps every candidate."""
    fin = np.isfinite(scores)
    s = np.where(fin, scores, np.inf)
    best = s.min(axis=1, keepdims=True)
    rank = np.argsort(np.argsort(s, axis=1, kind="stable"), axis=1, kind="stable")
    alive = fin & (s <= prune * best) & (rank < keep)
    alive[~fin.any(axis=1)] = True
    return np.asarray(alive, dtype=bool)


def pooled_scores(err: NDArray[np.float64], cls_score: NDArray[np.float64], n_own: NDArray[np.int64],
                  pool: float, /) -> NDArray[np.float64]:
    """Per gap and candidate the score the weights use: the geometric mean of the gap's own
    relative pseudo-gap error (weight ``n_own``, its number of pseudo-gaps) and its class's score
    (weight ``pool``); either alone where the other is missing."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.exp(_pool_logs(_log_ratios(err), np.log(cls_score), n_own, pool))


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
        Probe gaps per class (joint, length band), spread evenly over the class's gaps: every
        candidate is scored on their pseudo-gaps (a take with a few gaps per class scores every
        candidate on every gap).
    keep
        Candidates a class keeps after its probes (the best by the pooled score).
    pool
        Weight of the class's score beside a gap's own pseudo-gaps (one per pseudo-gap); 0 = each
        gap by its own pseudo-gaps alone.
    short_frames
        Gaps of at most this many frames use the local candidates only (0 = none: the real
        occlusion patterns mix 1-2 frame gaps into longer losses, and there the donor and
        pose-space candidates matter; 2 saves about a fifth of the time on long Azure takes).
    pose_frames
        The pose-space candidates (``kalman``, ``pca``) skip gaps shorter than this.
    min_share
        A candidate whose mean weight over a class's probes is below this share is not run on
        the class's gaps (a cost saving; 0 = every candidate in the running is run).
    pseudo_rings
        For the expected error (:meth:`pseudo_fills`): 1 (default) the pseudo-gaps it scored on;
        2 also fills the pseudo-gaps two gap lengths away with each gap's own weights (one more
        call per candidate with weight; out of sample: those weights never saw them), which the
        expected error then measures too. The real fill does not depend on it.
    per_side
        Pseudo-gaps scored on each side of a gap (``pseudo_spans``'s ``per_side``: the k-th at
        ``k * (length + MARGIN)`` frames); the expected error's pseudo-gap fills stay on the
        nearest one a side, each weighed with the gap's other pseudo-gaps (leave-one-out).
        Default 1: more was not better on every group of the bench (``docs/benchmarks.md``,
        "oracle bounds and the weights (avg-rows)").
    proxy
        Also score every candidate on a neighbouring joint hidden at the gap's own frames, when it
        is observed there (the mirror joint, else the parent, else a child): the same motion phase
        on another joint; its error counts as one more pseudo-gap (a proxy that a candidate cannot
        fill is left out for that gap). Off by default: on four bench draws it lowers 28 of the
        32 pooled figures and the rows above the best baseline 50 -> 38, but raises mocap's 3-6
        frame figure on one draw by 2.6 % and Azure's 15+ on another by 2.5 %
        (``docs/benchmarks.md``, "oracle bounds and the weights (avg-rows)"); it cost about the
        same as without it on the 10-minute squat, not measured on the walk.
    c1_candidates
        Candidates whose estimates (pseudo-gaps and gaps alike) get the C1 edge correction of
        ``fill(c1_edges=True)`` (:func:`skelfix.filling._curves.c1_edges`). Empty by default: on
        ``pca``/``kalman`` it was within 1 % either way on 15+ frame gaps and -4 to +7 % on 3-6
        frame gaps (``docs/benchmarks.md``, "C1 edges in the fill (edge-c1)").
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
    keep: int = 4
    pool: float = 2.0
    short_frames: int = 0
    pose_frames: int = 3
    min_share: float = 0.01
    pseudo_rings: int = 1
    per_side: int = 1
    proxy: bool = False
    c1_candidates: tuple[str, ...] = ()   # off: docs/benchmarks.md, "C1 edges in the fill (edge-c1)"

    def validate(self) -> None:
        c = self.candidates
        check_param("average", "candidates", c,
                    isinstance(c, tuple) and len(c) > 0
                    and all(isinstance(x, str) and x not in _EXCLUDED for x in c),
                    "a non-empty tuple of fill method names (not 'average' or 'auto')")
        c1 = self.c1_candidates
        check_param("average", "c1_candidates", c1,
                    isinstance(c1, tuple) and all(isinstance(x, str) for x in c1),
                    "a tuple of candidate names whose estimates get fill's C1 edge correction")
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
        check_param("average", "keep", self.keep,
                    isinstance(self.keep, int) and not isinstance(self.keep, bool) and self.keep >= 1,
                    "an int >= 1")
        check_param("average", "short_frames", self.short_frames,
                    isinstance(self.short_frames, int) and not isinstance(self.short_frames, bool)
                    and self.short_frames >= 0, "an int >= 0")
        check_param("average", "pose_frames", self.pose_frames,
                    isinstance(self.pose_frames, int) and not isinstance(self.pose_frames, bool)
                    and self.pose_frames >= 0, "an int >= 0")
        check_param("average", "min_share", self.min_share,
                    _is_num(self.min_share) and 0 <= self.min_share < 1, "a float in [0, 1)")
        check_param("average", "per_side", self.per_side,
                    isinstance(self.per_side, int) and not isinstance(self.per_side, bool)
                    and 1 <= self.per_side <= 64, "an int in 1..64")
        check_param("average", "proxy", self.proxy, isinstance(self.proxy, bool), "True or False")
        check_param("average", "pool", self.pool, _is_num(self.pool) and 0 <= self.pool <= 1e6,
                    "a float in [0, 1e6]")
        check_param("average", "pseudo_rings", self.pseudo_rings,
                    self.pseudo_rings in (1, 2) and not isinstance(self.pseudo_rings, bool), "1 or 2")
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
        out = self._call_raw(name, pos, time, want, skeleton)
        if name in self.c1_candidates:   # the C1 edge correction of fill(c1_edges=True), on this candidate
            from ._curves import c1_edges

            wrote = want & np.isfinite(out).all(axis=2)
            if wrote.any():
                tmp = np.where(wrote[..., None], out, pos)
                c1_edges(tmp, ~np.isnan(pos[..., 0]), wrote, np.asarray(time, dtype=np.float64))
                out[wrote] = tmp[wrote]
        return out

    def _call_raw(self, name: str, pos: NDArray[np.float64], time: NDArray[np.float64],
                  want: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        from . import get_method

        fm = get_method(name)
        out = np.full(pos.shape, np.nan)
        if not want.any():
            return out
        if name in _LOCAL or name in _TAKE:
            est = np.asarray(fm.fill_array(np.array(pos, copy=True), time, fillable=want,
                                           skeleton=skeleton), dtype=np.float64)
            out[want] = est[want]
            return out
        dt = float(np.median(np.diff(time))) if time.size > 1 else 1.0
        ctx = max(1, int(round(self.context_s / dt)))
        chunk = max(1, int(round(self.chunk_s / dt)))
        rows = np.asarray(want.any(axis=1), dtype=bool)
        wins = _chunks(rows, ctx, chunk)
        if sum(hi - lo for lo, hi, _, _ in wins) >= _WHOLE_SHARE * pos.shape[0]:
            wins = [(0, pos.shape[0], 0, pos.shape[0])]   # the windows cover most of the take: one call
        for lo, hi, c0, c1 in wins:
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
        out, pseudo = self._fill(positions, time, fillable, skeleton)
        # the pseudo-gap fills of this call, for :meth:`pseudo_fills` (the instance's own dict, as
        # ``functools.cached_property`` does: not a parameter, not in ``get_params``)
        self.__dict__["_pseudo"] = pseudo
        return out

    def pseudo_fills(self, positions: NDArray[np.float64], fillable: NDArray[np.bool_],
                     /) -> PseudoFills | None:
        """The average's own fill of the pseudo-gaps beside every gap of its last
        :meth:`fill_array` call, if that call had these ``positions`` (NaN where missing) and
        ``fillable``; else None.

        The pseudo-gaps are those of :func:`skelfix.filling.auto.pseudo_spans` (one a side),
        hidden together with the real gaps missing, as :func:`skelfix.expected_error.expected_errors`
        hides them. The candidates' estimates there are the ones their scoring made (a candidate
        not scored on a pseudo-gap it needs is run on it); each pseudo-gap takes the combination
        the real gap's rule gives with that pseudo-gap *left out* of the evidence: its gap's other
        pseudo-gap and its class's score without it, so that its own error does not choose its
        weights (see :class:`PseudoFills`). None when ``per="group"``.
        """
        pf = self.__dict__.get("_pseudo")
        if pf is None or not pf.matches(positions, fillable):
            return None
        return pf

    def _fill(self, positions: NDArray[np.float64], time: NDArray[np.float64],
              fillable: NDArray[np.bool_], skeleton: Skeleton
              ) -> tuple[NDArray[np.float64], PseudoFills | None]:
        pos = np.asarray(positions, dtype=np.float64)
        time = np.asarray(time, dtype=np.float64)
        fillable = np.asarray(fillable, dtype=bool)
        out = np.array(pos, copy=True)
        names = self.available()
        if not names or not fillable.any():
            return out, None
        key = _fingerprint(pos, fillable)
        n, nj = fillable.shape
        obs = ~np.isnan(pos[..., 0])
        gaps_, spans, pmask = pseudo_spans(obs, fillable, self.per_side)
        # the pseudo-gaps the expected error hides (pseudo_spans one a side: the nearest each way)
        near = [[pb - pa + MARGIN == abs(pa - a) for pa, pb in sl]
                for (_j, a, _b), sl in zip(gaps_, spans, strict=True)]
        csum = np.vstack([np.zeros((1, nj), dtype=np.int64), np.cumsum(obs, axis=0)])
        for i, (j, a, b) in enumerate(gaps_):
            if not spans[i]:
                spans[i] = _fallback_spans(obs, j, a, b, csum)
                near[i] = [True] * len(spans[i])      # the expected error measures on these too
                for pa, pb in spans[i]:
                    pmask[pa:pb, j] = True
        span_j = [[j] * len(sl) for (j, _a, _b), sl in zip(gaps_, spans, strict=True)]
        span_px = [[False] * len(sl) for sl in spans]
        if self.proxy:
            # the gap's own frames on a neighbouring joint observed there (the mirror joint, else
            # the parent, else a child): the same motion phase, another joint
            par = np.asarray(skeleton.parents, dtype=np.int64)
            mirror: dict[int, list[int]] = {}
            for l_, r_ in skeleton.symmetric_pairs:
                mirror[int(l_)], mirror[int(r_)] = [int(r_)], [int(l_)]
            for i, (j, a, b) in enumerate(gaps_):
                if a < 1 or b >= n:
                    continue
                for jp in mirror.get(j, []) + [int(par[j])] + np.flatnonzero(par == j).tolist():
                    if jp < 0 or not obs[a - 1:b + 1, jp].all() or pmask[a - 1:b + 1, jp].any():
                        continue
                    spans[i].append((a, b))
                    span_j[i].append(jp)
                    span_px[i].append(True)
                    near[i].append(False)
                    pmask[a:b, jp] = True
                    break
        ng, nc = len(gaps_), len(names)
        hid = np.where(pmask[..., None], np.nan, pos)
        err = np.full((ng, nc), np.nan)
        tried = np.zeros((ng, nc), dtype=bool)     # where each candidate was scored
        gj = np.array([g[0] for g in gaps_], dtype=np.int64)
        glen = np.array([g[2] - g[1] for g in gaps_], dtype=np.int64)
        has = np.array([bool(s) for s in spans], dtype=bool)
        cls = class_of(gj, glen)
        probe = probe_gaps(cls, has, self.probe)

        # gaps of at most `short_frames` frames: the local candidates only (the pose-space and donor
        # methods cost per frame of context or per gap, and gain little on a frame or two)
        local = np.array([nm in _LOCAL for nm in names])
        pose = np.array([nm in _POSE for nm in names])
        allowed = ((glen[:, None] > self.short_frames) | local[None, :]) & (
            (glen[:, None] >= self.pose_frames) | ~pose[None, :])

        # every pseudo-gap sample once, flat: its row, joint, span and gap
        sp_gap = np.array([i for i, sl in enumerate(spans) for _ in sl], dtype=np.int64)
        sp_a = np.array([pa for sl in spans for pa, _ in sl], dtype=np.int64)
        sp_b = np.array([pb for sl in spans for _, pb in sl], dtype=np.int64)
        sp_j = np.array([x for sl in span_j for x in sl], dtype=np.int64)
        sp_px = np.array([x for sl in span_px for x in sl], dtype=bool)   # a proxy pseudo-gap
        n_spo = np.bincount(sp_gap[~sp_px], minlength=ng).astype(np.float64)
        err_own = np.full((ng, nc), np.nan)
        px_fail = np.zeros((ng, nc), dtype=bool)
        s_rows, s_span = _flat_samples(sp_a, sp_b)
        s_cols = sp_j[s_span]
        n_sp = np.bincount(sp_gap, minlength=ng).astype(np.float64)
        # each candidate's estimate of every pseudo-gap sample, and its error per pseudo-gap
        # (kept for the pseudo-gap fills of the expected error, see pseudo_fills)
        pest = np.full((nc, s_rows.size, 3), np.nan)
        serr = np.full((sp_a.size, nc), np.nan)
        scored = np.zeros((sp_a.size, nc), dtype=bool)

        def estimate(k: int, sp_sel: NDArray[np.bool_]) -> None:
            """Candidate ``k`` on the pseudo-gaps ``sp_sel`` (in ``hid``): estimates and errors."""
            on = sp_sel[s_span]
            want = np.zeros_like(pmask)
            want[s_rows[on], s_cols[on]] = True
            est = self._call(names[k], hid, time, want, skeleton)[s_rows[on], s_cols[on]]
            pest[k, on] = est
            d = np.linalg.norm(est - pos[s_rows[on], s_cols[on]], axis=1)
            span_ids = s_span[on]
            tot = np.bincount(span_ids, weights=np.nan_to_num(d, nan=0.0), minlength=sp_a.size)
            bad = np.bincount(span_ids, weights=~np.isfinite(d), minlength=sp_a.size)
            span_mean = np.where(bad == 0, tot / np.maximum(sp_b - sp_a, 1), np.nan)
            serr[sp_sel, k] = span_mean[sp_sel]
            scored[sp_sel, k] = True

        def score(k: int, sel: NDArray[np.bool_]) -> None:
            sel = sel & has & allowed[:, k]
            if not sel.any():
                return
            mine = sel[sp_gap]
            estimate(k, mine)
            g_tot = np.bincount(sp_gap[mine], weights=np.nan_to_num(serr[mine, k], nan=0.0), minlength=ng)
            g_bad = np.bincount(sp_gap[mine], weights=~np.isfinite(serr[mine, k]), minlength=ng)
            e = np.where(g_bad == 0, g_tot / np.maximum(n_sp, 1.0), np.nan)
            err[sel, k] = e[sel]
            tried[sel, k] = True
            if sp_px.any():   # the same without the proxy, and whether the candidate filled the proxy
                mo = mine & ~sp_px
                o_tot = np.bincount(sp_gap[mo], weights=np.nan_to_num(serr[mo, k], nan=0.0), minlength=ng)
                o_bad = np.bincount(sp_gap[mo], weights=~np.isfinite(serr[mo, k]), minlength=ng)
                e_o = np.where((o_bad == 0) & (n_spo > 0), o_tot / np.maximum(n_spo, 1.0), np.nan)
                err_own[sel, k] = e_o[sel]
                mp = mine & sp_px
                px_fail[sp_gap[mp], k] = ~np.isfinite(serr[mp, k])

        # the local candidates on every gap's own pseudo-gaps, in one call each (their cost grows
        # with the gaps only); the others on each class's probe gaps alone (their weights on the
        # class's other gaps are the class's: a cost that stays bounded on a long take)
        for k in range(nc):
            score(k, np.ones(ng, dtype=bool) if local[k] else probe)
        # a proxy that a candidate could not fill (its neighbours missing there) is not evidence
        # about the gap: that gap is scored on its own pseudo-gaps alone, for every candidate
        px_bad: NDArray[np.bool_] = np.asarray(px_fail.any(axis=1), dtype=bool)
        if px_bad.any():
            err = np.where(px_bad[:, None], err_own, err)
        # the candidates each class keeps: the best `keep` by the probes' pooled score
        cscore = class_scores(err, cls, probe)
        alive = keep_best(cscore, self.prune, self.keep)       # (n_classes, nc)
        alive_g = alive[cls] & allowed
        err_all = err
        err = np.where(alive_g, err, np.nan)
        if self.per == "group":
            groups: dict[tuple[int, int], list[int]] = {}
            for i, (_j, a, b) in enumerate(gaps_):
                groups.setdefault((a, b), []).append(i)
            for idx in groups.values():
                e = err[idx]
                allf = np.isfinite(e).all(axis=0)
                err[np.ix_(np.asarray(idx, dtype=np.int64), np.flatnonzero(allf))] = e[:, allf].mean(axis=0)
        # every candidate the class keeps weighs on every gap: by its own pseudo-gaps where it was
        # scored, pooled with its class score (a candidate scored on the probes only: the class
        # score alone), the local candidates' scores on the other gaps put into the probes' currency
        tried_a = tried & alive_g
        complete = (tried_a | ~alive_g).all(axis=1)
        own_l, cls_l = gap_log_scores(err, tried_a, cls, np.ones(ng, dtype=bool), local, complete)
        n_own = np.array([len(s) for s in spans])
        sc = np.where(alive_g, np.exp(_pool_logs(own_l, cls_l[cls], n_own, self.pool)), np.nan)
        # a candidate with a negligible share of the weight on its class's probes is not run there
        small = _negligible(sc, probe, cls, self.prune, self.power, self.min_share)
        sc = np.where(small[cls], np.nan, sc)
        run = _in_running(sc, self.prune)
        # every real gap sample, flat: its row and its gap
        g_a = np.array([g[1] for g in gaps_], dtype=np.int64)
        g_b = np.array([g[2] for g in gaps_], dtype=np.int64)
        g_rows, g_id = _flat_samples(g_a, g_b)
        g_cols = gj[g_id]
        real = np.full((nc, g_rows.size, 3), np.nan)  # each candidate's estimate of the gap samples
        fin = np.zeros((ng, nc), dtype=bool)
        for k in range(nc):                       # the real gaps where each stays in the running
            on = run[g_id, k]
            if not on.any():
                continue
            want = np.zeros_like(fillable)
            want[g_rows[on], g_cols[on]] = True
            real[k] = self._call(names[k], pos, time, want, skeleton)[g_rows, g_cols]
            bad = np.bincount(g_id, weights=~np.isfinite(real[k]).all(axis=1), minlength=ng)
            fin[:, k] = run[:, k] & (bad == 0)
        matched = np.array([nm in _EDGE_MATCHED for nm in names])
        w, done = _weights(sc, fin, self.prune, self.power)
        comb = _blend(w, done, real, g_a, g_b, g_rows, g_id, matched)
        put = done[g_id]
        out[g_rows[put], g_cols[put]] = comb[put]
        if self.__dict__.get("_want_trace"):
            # what the weights were made of, for benchmarks/average_oracle.py (opt-in, private)
            self.__dict__["_trace"] = dict(
                names=list(names), gaps=list(gaps_), err=err_all, tried=tried, serr=serr,
                sp_gap=sp_gap, sp_a=sp_a, sp_b=sp_b, sc=sc, w=w, fin=fin, run=run, cls=cls,
                probe=probe, matched=matched, n_own=n_own, allowed=allowed, pest=pest,
                s_rows=s_rows, s_cols=s_cols, s_span=s_span, sp_px=sp_px)
        if self.per != "joint" or not sp_a.size:
            return out, None

        # ---- the pseudo-gaps' own fills, each weighed with itself left out (pseudo_fills) ----
        ns = sp_a.size
        # each pseudo-gap's evidence left out: the mean error of its gap's other pseudo-gaps (a
        # candidate counts as scored there when it was scored on all of them)
        cnt = (~sp_px | ~px_bad[sp_gap]).astype(np.float64)    # the pseudo-gaps the gap's rule counted
        n_oth = (np.bincount(sp_gap, weights=cnt, minlength=ng)[sp_gap] - cnt).astype(np.int64)
        fin_s = np.isfinite(serr)
        tot_e = np.stack([np.bincount(sp_gap, weights=cnt * np.nan_to_num(serr[:, k], nan=0.0), minlength=ng)
                          for k in range(nc)], axis=1)
        bad_e = np.stack([np.bincount(sp_gap, weights=cnt * ~fin_s[:, k], minlength=ng)
                          for k in range(nc)], axis=1)
        cnt_s = np.stack([np.bincount(sp_gap, weights=cnt * scored[:, k], minlength=ng)
                          for k in range(nc)], axis=1)
        c_ = cnt[:, None]
        oth_bad = bad_e[sp_gap] - c_ * ~fin_s
        t_loo = (n_oth[:, None] > 0) & allowed[sp_gap] & (cnt_s[sp_gap] - c_ * scored == n_oth[:, None])
        with np.errstate(invalid="ignore", divide="ignore"):
            e_loo = (tot_e[sp_gap] - c_ * np.where(fin_s, serr, 0.0)) / np.maximum(n_oth, 1)[:, None]
        e_loo = np.where(t_loo & (oth_bad == 0), e_loo, np.nan)
        n_loo = n_oth
        keep_span = np.array([x for sl in near for x in sl], dtype=bool)
        cs1 = _class_scores_loo(err_all, e_loo, cls, probe, sp_gap)
        alive_s = keep_best(cs1, self.prune, self.keep) & allowed[sp_gap]
        e2 = np.where(alive_s, e_loo, np.nan)
        t2 = t_loo & alive_s
        # the gap's rule with its row of evidence replaced by the other pseudo-gap's (the class's
        # other gaps keep the real pass's kept candidates: one pseudo-gap seldom changes which
        # `keep` a class keeps; with one gap per class the class is this gap alone): a candidate
        # scored on the probes only weighs by its class score, as on the real gap
        complete2 = (t2 | ~alive_s).all(axis=1)
        lr_g, d_g = _row_terms(err, tried_a, local, complete)
        lr_s, d_s = _row_terms(e2, t2, local, complete2)
        sums = _class_sums(lr_g, d_g, complete, cls, np.ones(ng, dtype=bool), int(cls.max()) + 1)
        mine_ = [_class_sums(lr, d, cp, np.arange(ns), np.ones(ns, dtype=bool), ns)
                 for lr, d, cp in ((lr_g[sp_gap], d_g[sp_gap], complete[sp_gap]), (lr_s, d_s, complete2))]
        c_s = cls[sp_gap]
        logr_s, cls_s = _class_logs(*(t[c_s] - g + n for t, g, n in zip(sums, mine_[0], mine_[1], strict=True)))
        own_s = lr_s - np.where(complete2, 0.0, logr_s)[:, None]
        sc_s = np.where(alive_s & ~small[c_s], np.exp(_pool_logs(own_s, cls_s, n_loo, self.pool)), np.nan)
        run_s = _in_running(sc_s, self.prune)
        for k in range(nc):   # a candidate in the running that was not scored there
            need = run_s[:, k] & ~scored[:, k] & keep_span
            if need.any():
                estimate(k, need)
        bad = np.stack([np.bincount(s_span, weights=~np.isfinite(pest[k]).all(axis=1), minlength=ns)
                        for k in range(nc)], axis=1)
        w_s, done_s = _weights(sc_s, run_s & (bad == 0), self.prune, self.power)
        comb_s = _blend(w_s, done_s, pest, sp_a, sp_b, s_rows, s_span, matched)
        # every pseudo-gap the expected error hides: the nearest one a side, or the shorter ones of a
        # gap without room for its length (the expected error measures it on the same ones:
        # fallback_spans)
        keep_s = done_s[s_span] & keep_span[s_span]
        rows_, cols_, vals_ = [s_rows[keep_s]], [s_cols[keep_s]], [comb_s[keep_s]]
        ring_ = [np.ones(int(keep_s.sum()), dtype=np.int8)]
        if self.pseudo_rings >= 2:
            r2 = self._ring_two(pos, time, skeleton, fillable, obs, gaps_, gj, w, done, names, matched)
            if r2 is not None:
                rows_.append(r2[0])
                cols_.append(r2[1])
                vals_.append(r2[2])
                ring_.append(np.full(r2[0].size, 2, dtype=np.int8))
        return out, PseudoFills(key=key, rows=np.concatenate(rows_), cols=np.concatenate(cols_),
                                values=np.concatenate(vals_), ring=np.concatenate(ring_))

    def _ring_two(self, pos: NDArray[np.float64], time: NDArray[np.float64], skeleton: Skeleton,
                  fillable: NDArray[np.bool_], obs: NDArray[np.bool_],
                  gaps_: list[tuple[int, int, int]], gj: NDArray[np.int64], w: NDArray[np.float64],
                  done: NDArray[np.bool_], names: list[str], matched: NDArray[np.bool_]
                  ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]] | None:
        """The pseudo-gaps two gap lengths away (:func:`pseudo_spans` with two a side), filled
        with the real gap's own weights ``w``: those were chosen on the pseudo-gaps one length
        away and the class, never on these, so this is the real gap's rule scored out of sample
        (the nearer pseudo-gaps are observed meanwhile, as they were for the real fill). One call
        per candidate with weight there. Returns their samples' rows, columns and values."""
        g2, spans2, _m = pseudo_spans(obs, fillable, 2)
        t_gap, t_a, t_b = [], [], []
        for i, ((_j, a, b), mine) in enumerate(zip(g2, spans2, strict=True)):
            if not done[i]:
                continue
            for pa, pb in mine:
                if abs(pa - a) == 2 * (b - a + MARGIN):
                    t_gap.append(i)
                    t_a.append(pa)
                    t_b.append(pb)
        if not t_gap:
            return None
        tg = np.array(t_gap, dtype=np.int64)
        ta = np.array(t_a, dtype=np.int64)
        tb = np.array(t_b, dtype=np.int64)
        rows, sid = _flat_samples(ta, tb)
        cols = gj[tg][sid]
        hid = np.array(pos, copy=True)
        hid[rows, cols] = np.nan
        nc = len(names)
        est = np.full((nc, rows.size, 3), np.nan)
        wt = w[tg]                                           # (spans, candidates)
        for k in range(nc):
            on = wt[sid, k] > 0
            if not on.any():
                continue
            want = np.zeros_like(fillable)
            want[rows[on], cols[on]] = True
            est[k, on] = self._call(names[k], hid, time, want, skeleton)[rows[on], cols[on]]
        bad = np.stack([np.bincount(sid, weights=~np.isfinite(est[k]).all(axis=1), minlength=tg.size)
                        for k in range(nc)], axis=1)
        # a candidate that gave no estimate of a span leaves it to the others, renormalised
        wt = np.where(bad == 0, wt, 0.0)
        tot = wt.sum(axis=1, keepdims=True)
        ok = tot[:, 0] > 0
        wt = np.where(tot > 0, wt / np.where(tot > 0, tot, 1.0), 0.0)
        comb = _blend(wt, ok, np.where(np.isfinite(est), est, 0.0), ta, tb, rows, sid, matched)
        keep = ok[sid]
        return rows[keep], cols[keep], comb[keep]


def _fingerprint(pos: NDArray[np.float64], fillable: NDArray[np.bool_]) -> bytes:
    """A digest of the known values, the missing samples and ``fillable``: which call made a
    :class:`PseudoFills`."""
    h = hashlib.blake2b(digest_size=16)
    nan = np.isnan(pos)
    h.update(np.asarray(pos.shape, dtype=np.int64).tobytes())
    h.update(np.packbits(nan).tobytes())
    h.update(np.packbits(fillable).tobytes())
    h.update(np.where(nan, 0.0, pos).tobytes())
    return h.digest()


@dataclass(frozen=True)
class PseudoFills:
    """What ``average`` wrote into the pseudo-gaps beside the gaps of one fill (the pseudo-gap
    samples ``rows, cols`` and their ``values``): the fill :func:`skelfix.expected_error.expected_errors`
    would otherwise make by running the whole average once more on them.

    Each pseudo-gap is weighed as its gap is, with the evidence the gap had that does not come from
    the pseudo-gap itself (leave-one-out): the gap's other pseudo-gap (if it has two), the class's
    score over its other gaps and that other pseudo-gap, the candidates the class keeps chosen from
    the same. The gap's own weights would be chosen *with* the pseudo-gap's error, an optimistic
    estimate; running the average again on the pseudo-gaps chooses weights on pseudo-gaps of
    pseudo-gaps, one of which falls on the real gap (missing), a pessimistic one.
    """

    key: bytes
    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    values: NDArray[np.float64]
    #: per sample, 1 for the pseudo-gaps one gap length away (or shorter), 2 for those two
    #: lengths away (weighed with the real gap's own weights, see ``Average._ring_two``)
    ring: NDArray[np.int8] | None

    @property
    def rings(self) -> int:
        """The largest ring held."""
        return 1 if self.ring is None or not self.ring.size else int(self.ring.max())

    def matches(self, positions: NDArray[np.float64], fillable: NDArray[np.bool_]) -> bool:
        pos = np.asarray(positions, dtype=np.float64)
        fill_ = np.asarray(fillable, dtype=bool)
        return pos.shape[:2] == fill_.shape and _fingerprint(pos, fill_) == self.key

    def array(self, shape: tuple[int, ...], ring: int = 1) -> NDArray[np.float64]:
        """The fills of the pseudo-gaps of ``ring`` as an array of ``shape``
        ``(n_frames, n_joints, 3)``, NaN elsewhere."""
        out = np.full(shape, np.nan)
        sel = (np.ones(self.rows.size, dtype=bool) if self.ring is None
               else np.asarray(self.ring == ring))
        if self.ring is None and ring != 1:
            return out
        out[self.rows[sel], self.cols[sel]] = self.values[sel]
        return out


def _negligible(sc: NDArray[np.float64], probe: NDArray[np.bool_], cls: NDArray[np.int64], prune: float,
                power: float, min_share: float) -> NDArray[np.bool_]:
    """``(n_classes, n_candidates)``: the candidates whose mean weight (:func:`_weights`) over the
    class's probe gaps is below ``min_share`` (never a class's only candidate with weight)."""
    ncls = int(cls.max()) + 1 if cls.size else 0
    nc = sc.shape[1]
    if min_share <= 0 or not probe.any():
        return np.zeros((ncls, nc), dtype=bool)
    w, _ = _weights(sc[probe], np.isfinite(sc[probe]), prune, power)
    tot = np.zeros((ncls, nc))
    np.add.at(tot, cls[probe], w)
    cnt = np.bincount(cls[probe], minlength=ncls).astype(np.float64)
    share = tot / np.maximum(cnt, 1.0)[:, None]
    small = (cnt[:, None] > 0) & (share < min_share)
    small &= (share >= min_share).any(axis=1, keepdims=True)
    return np.asarray(small, dtype=bool)


def _in_running(sc: NDArray[np.float64], prune: float) -> NDArray[np.bool_]:
    """The candidates run on each gap: a finite score within ``prune`` of the gap's best (the
    first candidate on a gap without any score)."""
    best = np.min(np.where(np.isfinite(sc), sc, np.inf), axis=1)
    run = np.isfinite(sc) & (sc <= prune * best[:, None])
    run[~np.isfinite(best), 0] = True         # a gap without any score takes the first candidate
    return np.asarray(run, dtype=bool)


def _weights(sc: NDArray[np.float64], fin: NDArray[np.bool_], prune: float, power: float
             ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Per gap the normalised weights ``(best / score) ** power`` of the candidates that gave an
    estimate (``fin``) within ``prune`` of the best of them, and whether the gap has any."""
    ok = fin & np.isfinite(sc)
    s_ok = np.where(ok, sc, np.inf)
    s0 = s_ok.min(axis=1, keepdims=True)
    ok &= s_ok <= prune * s0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        w = np.where(ok, (np.maximum(s0, 1e-12) / np.maximum(np.where(ok, sc, 1.0), 1e-12)) ** power, 0.0)
    # a gap whose finite candidates have no score takes the first of them
    lone = ~ok.any(axis=1) & fin.any(axis=1)
    w[lone, np.argmax(fin[lone], axis=1)] = 1.0
    tot_w = w.sum(axis=1, keepdims=True)
    w = np.where(tot_w > 0, w / np.where(tot_w > 0, tot_w, 1.0), 0.0)
    return w, tot_w[:, 0] > 0


def _blend(w: NDArray[np.float64], done: NDArray[np.bool_], est: NDArray[np.float64],
           g_a: NDArray[np.int64], g_b: NDArray[np.int64], g_rows: NDArray[np.int64],
           g_id: NDArray[np.int64], matched: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The weighted combination of the candidates' estimates ``est`` ``(n_candidates, samples, 3)``
    of the flat gap samples (``g_rows``, gap ``g_id`` of frames ``g_a .. g_b-1``), blended onto the
    edge-continuous candidates' own combination at each gap's first and last frame, by their
    share of the gap's weight (the shift is 0 where they have none, full where they have all)."""
    comb = np.zeros((g_rows.size, 3))
    for k in np.flatnonzero((w > 0).any(axis=0)).tolist():
        wk = w[g_id, k]
        use = wk > 0
        comb[use] += wk[use, None] * est[k][use]
    edge = done & (w[:, ~matched] > 0).any(axis=1) & (w[:, matched] > 0).any(axis=1)
    if edge.any():
        # the combination shifted, faded linearly across the gap, toward the edge-continuous
        # candidates' own combination at the gap's first and last frame
        wm = np.where(matched[None, :], w, 0.0)
        wm /= np.where(wm.sum(axis=1, keepdims=True) > 0, wm.sum(axis=1, keepdims=True), 1.0)
        ref = np.zeros_like(comb)
        for k in np.flatnonzero((wm > 0).any(axis=0)).tolist():
            wk = wm[g_id, k]
            use = wk > 0
            ref[use] += wk[use, None] * est[k][use]
        first = np.concatenate([[0], np.cumsum(g_b - g_a)[:-1]])
        last = first + (g_b - g_a) - 1
        m_ = (g_b - g_a)[g_id]
        u = np.where(m_ > 1, (g_rows - g_a[g_id]) / np.maximum(m_ - 1, 1), 0.0)[:, None]
        # shifted by the edge-continuous candidates' share of the weight only: a combination
        # dominated by a pose-space candidate keeps its shape (the reference is an estimate too)
        share = np.where(matched[None, :], w, 0.0).sum(axis=1)[g_id, None]
        d0 = share * (ref[first] - comb[first])[g_id]
        d1 = share * (ref[last] - comb[last])[g_id]
        on = edge[g_id]
        comb[on] += ((1 - u) * d0 + u * d1)[on]
    return comb


def _class_scores_loo(err: NDArray[np.float64], e_loo: NDArray[np.float64], cls: NDArray[np.int64],
                      sel: NDArray[np.bool_], owner: NDArray[np.int64]) -> NDArray[np.float64]:
    """:func:`class_scores` of the class of each row's gap ``owner`` with that gap's row of ``err``
    replaced by the row's ``e_loo`` (the evidence left when one pseudo-gap is left out)."""
    lr, ok, tot, cnt = _complete_sums(err, cls, sel)
    lr1 = _log_ratios(e_loo)
    ok1 = sel[owner] & np.isfinite(lr1).all(axis=1)
    c = cls[owner]
    t = tot[c] - np.where(ok[owner, None], lr[owner], 0.0) + np.where(ok1[:, None], lr1, 0.0)
    k = cnt[c] - ok[owner] + ok1
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return np.where(k[:, None] > 0.5, np.exp(t / np.maximum(k, 1.0)[:, None]), np.nan)
