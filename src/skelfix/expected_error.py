"""The expected error of every span :func:`skelfix.repair` fills: what it writes, constraint included.

The fill method that filled the real gaps fills *pseudo-gaps* once more: same-joint, same-length
stretches of observed data cut beside each gap (:func:`skelfix.filling.auto.pseudo_spans`), one a
side where there is room by default (:data:`PER_SIDE`; ``per_side=2`` for two), with the real gaps
missing as they were. Those one gap length away are filled together, then (with two a side) those
two lengths away (the nearer ones observed again):
a pseudo-gap is never filled with another pseudo-gap of its gap on its far side, which would make
it harder than the gap itself. A gap without room for one of its length is measured on shorter
ones beside it (:func:`skelfix.filling.auto.fallback_spans`, as ``average`` scores it). The same
bone-length constraint stage the repair runs is applied to those fills, with the length
statistics the repair measured on the take (:func:`skelfix.constrain.length_stats`, passed in,
not measured twice), and the 3-D error of each pseudo-gap against the hidden samples is one
measurement of what the method does to this joint, for this length, in this part of the take.
``average`` hands over its own fills of its pseudo-gaps (one a side) instead
(:func:`own_pseudo_fills`).

Pseudo-gaps are the same length and the same joint, but not the same motion: a gap in a fast kick
is harder than the slow stretch beside it. Each pseudo-gap's error is therefore rescaled by how much
harder the gap's span looks than the pseudo-gap's, measured on what is observed in both
(:func:`span_difficulty`): the joints nearest to the gap's joint in the skeleton that are observed
throughout the gap (how far their motion departs from the straight line between the span's edges),
and the gap's joint itself at the span's edges (its speed there). The error is taken as
proportional to the difficulty, and the difficulty ratio as the geometric mean of those two ratios,
each an imperfect view of the same thing; each measure is floored at what the take's own noise
makes of it (:meth:`_Spans.noise`, measured on the take: a ratio of two noise values says nothing
of difficulty); nothing is fitted. The gap's expected error is the mean of its rescaled pseudo-gap
errors.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._errors import check_param
from .constrain import LengthStats, bone_lengths
from .filling.auto import MARGIN, fallback_spans, pseudo_spans
from .motion import Motion

__all__ = ["expected_errors", "expected_error_parts", "combine_parts", "pseudo_gap_errors",
           "own_pseudo_fills", "span_difficulty", "PER_SIDE", "OWN_PER_SIDE"]

#: pseudo-gaps cut on each side of a gap (``k * (length + MARGIN)`` frames away, ``k = 1 ..``)
#: for a method run on them. One a side by default: two a side (four measurements of a gap where
#: there is room) made the estimate steadier (dsra met the honesty targets in 10 of 12 group-seeds
#: against 8 of 12 with one a side) but cost ``repair`` 1.63x its CPU time on a 10-minute take,
#: more than the repair's own budget allows (docs/benchmarks.md "Issue 10: the expected error,
#: honest"); ``expected_errors(per_side=2)`` gives it
PER_SIDE = 1
#: pseudo-gaps a side of ``average``'s own fills by default (the one a side it scores on)
OWN_PER_SIDE = 1
#: least floors of the two difficulty measures (m, m/s), under the take's own noise floors
#: (:meth:`_Spans.noise`): they keep a still take from dividing by zero
_CHORD_FLOOR = 1e-4
_SPEED_FLOOR = 1e-2


def own_pseudo_fills(method: Any, positions: NDArray[np.float64], wrote: NDArray[np.bool_],
                     /) -> NDArray[np.float64] | None:
    """The pseudo-gap fill ``method`` made itself while filling ``positions`` (NaN where missing)
    at ``wrote``, as an ``(n_frames, n_joints, 3)`` array (NaN outside the pseudo-gaps), or None.

    A method that scores itself on the pseudo-gaps of :func:`skelfix.filling.auto.pseudo_spans`
    (``average``) offers them through ``method.pseudo_fills(positions, fillable)``, which returns
    None unless its last fill was of these positions and this mask; every other method is run
    on the pseudo-gaps (:func:`pseudo_gap_errors`)."""
    hook = getattr(method, "pseudo_fills", None)
    if hook is None:
        return None
    pf = hook(positions, wrote)
    return None if pf is None else np.asarray(pf.array(np.shape(positions)), dtype=np.float64)


def pseudo_gap_errors(
    masked: Motion,
    wrote: NDArray[np.bool_],
    method: Any,
    /,
    *,
    constrain: bool = True,
    lengths: NDArray[np.float64] | None = None,
    stats: LengthStats | None = None,
    per_side: int | None = None,
    source: Motion | None = None,
) -> tuple[list[tuple[int, int, int]], list[list[tuple[int, int, float]]]]:
    """The pseudo-gaps of every filled run and the error (m) ``method`` makes on each.

    Returns ``(gaps, errors)``: ``gaps[i] = (joint, start, stop)`` one per run of ``wrote`` (joint
    then time order) and ``errors[i]`` a list of ``(start, stop, error)`` of its measured
    pseudo-gaps (mean 3-D distance to the hidden samples over the span, after the constraint when
    ``constrain``). Pseudo-gaps of all gaps are filled in one call.

    ``source`` (see :func:`expected_errors`): ``masked`` was made from it by setting samples to
    NaN, for this call alone; the pseudo-gaps are then hidden in ``masked``'s own array, the hidden
    values read from ``source``, and ``masked``'s array is put back as it was before returning.
    """
    check_param("pseudo_gap_errors", "per_side", per_side,
                per_side is None or (isinstance(per_side, int) and not isinstance(per_side, bool)
                                     and per_side >= 1), "None or an int >= 1")
    pos = np.asarray(masked.positions)
    n, nj = pos.shape[:2]
    present = ~np.isnan(pos[..., 0])
    # a method that already filled pseudo-gaps beside the gaps while filling them (``average``)
    # hands its fills over instead of being run again (see own_pseudo_fills), ring by ring
    hook = getattr(method, "pseudo_fills", None)
    own = hook(pos, wrote) if hook is not None and wrote.any() else None
    if own is not None and per_side is not None and per_side > own.rings:
        own = None        # more pseudo-gaps asked for than it holds: the method is run on them
    if per_side is None:
        per_side = own.rings if own is not None else PER_SIDE
    gaps_, spans, pseudo = pseudo_spans(present, np.asarray(wrote, dtype=bool), per_side)
    # a gap without room for a same-length pseudo-gap one length away (a long gap in a short take,
    # or beside other missing data) is measured on shorter ones beside it, as ``average`` scores
    # it (its own pseudo-gap fills cover them too); the difficulty ratio carries the length
    # difference
    csum = None
    for i, (j, a, b) in enumerate(gaps_):
        if not any(abs(pa - a) == b - a + MARGIN for pa, _pb in spans[i]):
            if csum is None:
                csum = np.zeros((n + 1, nj), dtype=np.int64)
                np.cumsum(present, axis=0, out=csum[1:])
            short = fallback_spans(present, j, a, b, csum)
            spans[i] = short + spans[i]
            for pa, pb in short:
                pseudo[pa:pb, j] = True
    # where the values of ``masked`` are read (the same wherever ``present``)
    consume = (source is not None and pos.flags.owndata and pos.dtype == np.float64
               and not np.shares_memory(pos, source.positions))
    truth = np.asarray(source.positions) if consume and source is not None else pos
    if own is not None:
        consume = False   # nothing is hidden: masked's array is only read
        truth = pos

    def measure(hide: NDArray[np.bool_], ring: int) -> tuple[NDArray[np.float64], NDArray[Any]]:
        """The pseudo-gaps ``hide`` filled at once (or the method's own fills of that ring): per
        joint and frame the error, and the cumulative count of unmeasured frames."""
        vals = np.zeros(0)
        fi = ji = np.zeros(0, dtype=np.intp)
        if hide.any():
            if own is not None:
                est = np.asarray(own.array(pos.shape, ring), dtype=np.float64)
                est[~hide] = np.nan
            else:
                # (memory: the method gets the hidden copy itself, or masked's own array with
                # ``source``, and the constraint works in place on its fill, see
                # docs/benchmarks.md "Long takes")
                if consume:
                    hid = pos
                    hid.setflags(write=True)   # ours alone (see source); put back below
                else:
                    hid = np.array(pos, copy=True)
                hid[hide] = np.nan
                est = np.asarray(method.fill_array(hid, masked.time, fillable=hide,
                                                   skeleton=masked.skeleton), dtype=np.float64)
                del hid   # the method may have written into it: masked's values, NaN at hide
            ok = hide & np.isfinite(est).all(axis=2)
            if constrain and ok.any():
                if not est.flags.writeable or not est.flags.owndata:
                    est = est.copy()
                np.copyto(est, truth, where=(~ok & present)[..., None])
                est[~present | (hide & ~ok)] = np.nan
                est.setflags(write=False)
                tmp = masked.replace(positions=est, filled=np.asarray(masked.filled) | ok,
                                     op="pseudo_fill", params={})
                del est
                est = np.asarray(bone_lengths(tmp, lengths=lengths, stats=stats,
                                              in_place=True).positions)
                del tmp
            fi, ji = np.nonzero(ok)
            vals = np.linalg.norm(est[fi, ji] - truth[fi, ji], axis=1)
            del est
            if consume:
                # masked as it was (its values are source's where present, NaN elsewhere): the
                # difficulty of the spans is measured on it afterwards (the method may have
                # returned the array itself, and the constraint made its result read-only)
                pos.setflags(write=True)
                np.copyto(pos, truth, where=present[..., None])
                pos[~present] = np.nan
                pos.setflags(write=False)
        # per joint, contiguous, made only now that the fill is freed: the error of every measured
        # pseudo-gap frame, and the cumulative count of unmeasured frames (complete when 0)
        err_t = np.full((nj, n), np.nan)
        err_t[ji, fi] = vals
        del vals, fi, ji
        n_bad = np.zeros((nj, n + 1), dtype=np.int32 if n < 2**31 - 1 else np.int64)
        np.cumsum(~np.isfinite(err_t), axis=1, out=n_bad[:, 1:])
        return err_t, n_bad

    # the pseudo-gaps ``k`` lengths away are filled together, ring by ring (``k = 1`` and the
    # shorter ones first): a pseudo-gap has the real gap beside it missing, as now, but not another
    # pseudo-gap of the same gap on its other side (that would make it harder than the real gap,
    # whose pseudo-gaps are observed while it is filled)
    ring = [[1 if pb - pa < b - a else max(1, int(round(abs(pa - a) / (b - a + MARGIN))))
             for pa, pb in mine] for (_j, a, b), mine in zip(gaps_, spans, strict=True)]
    found: dict[tuple[int, int, int], float] = {}
    for k in range(1, per_side + 1):
        hide = np.zeros_like(pseudo)
        for (j, _a, _b), mine, rk in zip(gaps_, spans, ring, strict=True):
            for (pa, pb), r in zip(mine, rk, strict=True):
                if r == k:
                    hide[pa:pb, j] = True
        if not hide.any():
            continue
        err_t, n_bad = measure(hide, k)
        for (j, _a, _b), mine, rk in zip(gaps_, spans, ring, strict=True):
            for (pa, pb), r in zip(mine, rk, strict=True):
                if r == k and n_bad[j, pb] == n_bad[j, pa]:
                    e = err_t[j, pa:pb]
                    found[(j, pa, pb)] = float(e.sum() / e.size)   # = e.mean()
        del err_t, n_bad
    errors = [[(pa, pb, found[(j, pa, pb)]) for pa, pb in mine if (j, pa, pb) in found]
              for (j, _a, _b), mine in zip(gaps_, spans, strict=True)]
    return gaps_, errors


class _Spans:
    """Observed-data views of spans of one take (what :func:`span_difficulty` measures)."""

    def __init__(self, positions: NDArray[np.float64], time: NDArray[np.float64],
                 parents: Any) -> None:
        self.pos = np.asarray(positions, dtype=np.float64)
        self.t = np.asarray(time, dtype=np.float64)
        n, nj = self.pos.shape[:2]
        fin = np.isfinite(self.pos[..., 0])
        # (memory: int32 counts on a long take)
        self.csum: NDArray[np.signedinteger[Any]] = np.zeros(
            (n + 1, nj), dtype=np.int32 if n < 2**31 - 1 else np.int64)
        np.cumsum(fin, axis=0, out=self.csum[1:])
        self.adj: list[list[int]] = [[] for _ in range(nj)]
        for c, p in enumerate(parents):
            if p >= 0:
                self.adj[c].append(int(p))
                self.adj[int(p)].append(c)

    def noise(self) -> NDArray[np.float64]:
        """Per joint, the tracker's noise in this take (m): the median 3-D norm of the fourth
        difference of its positions over five frames running, over ``sqrt(70)`` (the fourth
        difference of white noise of deviation ``s`` has deviation ``sqrt(70) s``, so this is the
        median 3-D size of one noise sample, 1.54 ``s``; the fourth difference of human motion
        sampled at a tracker's rate is far smaller, so the motion does not count as noise).
        NaN for a joint never known in five frames running. Two spans' chords, or speeds, differ
        in a meaningful way only above what this noise makes of them (see :func:`expected_error_parts`)."""
        cached: NDArray[np.float64] | None = getattr(self, "_noise", None)
        if cached is not None:
            return cached
        n, nj = self.pos.shape[:2]
        out = np.full(nj, np.nan)
        if n >= 5:
            for u in range(nj):   # (memory: one joint's frames at a time on a long take)
                x = self.pos[:, u]
                d = np.linalg.norm(x[4:] - 4.0 * x[3:-1] + 6.0 * x[2:-2] - 4.0 * x[1:-3] + x[:-4],
                                   axis=1)
                d = d[np.isfinite(d)]
                if d.size:
                    out[u] = float(np.median(d)) / np.sqrt(70.0)
        self._noise = out
        return out

    def observed(self, u: int, lo: int, hi: int) -> bool:
        """Joint ``u`` known in every frame ``lo .. hi`` (inclusive)."""
        n = self.pos.shape[0]
        return 0 <= lo and hi < n and int(self.csum[hi + 1, u] - self.csum[lo, u]) == hi + 1 - lo

    def partners(self, j: int, a: int, b: int) -> list[int]:
        """The joints nearest to ``j`` in the skeleton (fewest bones away) known throughout the
        span ``a .. b-1`` and its edge frames ``a-1``, ``b``; the search does not pass through them."""
        seen, frontier = {j}, [j]
        out: list[int] = []
        while frontier and not out:
            nxt: list[int] = []
            for u in frontier:
                for v in self.adj[u]:
                    if v in seen:
                        continue
                    seen.add(v)
                    (out if self.observed(v, a - 1, b) else nxt).append(v)
            frontier = nxt
        return sorted(out)

    def chords(self, spans: list[tuple[int, int, list[int]]]) -> NDArray[np.float64]:
        """Per ``(a, b, joints)``: the mean distance of ``joints`` over ``a .. b-1`` from the
        straight line between their positions at the edge frames ``a-1`` and ``b`` (NaN unless all
        are known there). Batched by span length."""
        out = np.full(len(spans), np.nan)
        n = self.pos.shape[0]
        # one row per (span, joint); a span's value is the mean over its joints' rows
        item = np.array([i for i, (_a, _b, js) in enumerate(spans) for _ in js], dtype=np.intp)
        if item.size == 0:
            return out
        lo = np.array([a - 1 for a, _b, js in spans for _ in js], dtype=np.intp)
        hi = np.array([b for _a, b, js in spans for _ in js], dtype=np.intp)
        joint = np.array([u for _a, _b, js in spans for u in js], dtype=np.intp)
        inside = (lo >= 0) & (hi < n)
        loc, hic = np.clip(lo, 0, n - 1), np.clip(hi, 0, n - 1)
        known = inside & (self.csum[hic + 1, joint] - self.csum[loc, joint] == hic + 1 - loc)
        val = np.full(item.size, np.nan)
        for m in np.unique((hi - lo - 1)[known]):
            sel = np.flatnonzero(known & (hi - lo - 1 == m))
            fr = lo[sel, None] + np.arange(int(m) + 2)[None, :]          # (k, m + 2)
            t = self.t[fr]
            w = ((t[:, 1:-1] - t[:, :1]) / (t[:, -1:] - t[:, :1]))[..., None]
            x = self.pos[fr, joint[sel, None]]                           # (k, m + 2, 3)
            line = x[:, :1] * (1.0 - w) + x[:, -1:] * w
            val[sel] = np.linalg.norm(x[:, 1:-1] - line, axis=2).mean(axis=1)
        cnt = np.bincount(item, minlength=len(spans))
        tot = np.bincount(item, weights=val, minlength=len(spans))   # NaN where any joint is
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(cnt > 0, tot / np.where(cnt > 0, cnt, 1), np.nan)
        return out

    def speeds(self, joint: NDArray[np.intp], a: NDArray[np.intp],
               b: NDArray[np.intp]) -> NDArray[np.float64]:
        """Per span, the mean speed of its joint over the known frame steps ``a-2 -> a-1`` and
        ``b -> b+1`` just outside ``a .. b-1`` (NaN when neither is known)."""
        n = self.pos.shape[0]
        got = []
        for i0 in (a - 2, b):
            ok = (i0 >= 0) & (i0 + 1 < n)
            if n < 2:
                got.append(np.full(np.shape(i0), np.nan))
                continue
            i = np.clip(i0, 0, n - 2)
            # the steps at these frames only (memory: no take-sized difference array); the same
            # values as np.diff over the take
            d = np.linalg.norm(self.pos[i + 1, joint] - self.pos[i, joint], axis=1)
            got.append(np.where(ok, d / (self.t[i + 1] - self.t[i]), np.nan))  # NaN: an end missing
        both = np.stack(got)
        fin = np.isfinite(both)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(fin.any(axis=0), np.where(fin, both, 0.0).sum(axis=0) / fin.sum(axis=0),
                            np.nan)


def span_difficulty(
    positions: NDArray[np.float64],
    time: NDArray[np.float64],
    parents: Any,
    joint: int,
    start: int,
    stop: int,
    /,
    partners: list[int] | None = None,
) -> tuple[list[int], float, float]:
    """How hard a span of one joint is to fill, from what is known around it.

    Returns ``(partners, chord, speed)``: the joints nearest to ``joint`` in the skeleton known
    throughout ``start - 1 .. stop`` (or the given ``partners``), their mean distance (m) from the
    straight line between the span's edge frames over the span (NaN unless all are known there),
    and the joint's own mean speed (m/s) over the frame steps just outside the span (NaN when
    neither is known). :func:`expected_errors` rescales each pseudo-gap's error by the gap's
    difficulty against the pseudo-gap's, measured with the gap's partners on both.
    """
    sp = _Spans(positions, time, parents)
    ps = sp.partners(joint, start, stop) if partners is None else list(partners)
    ix = np.array([joint], dtype=np.intp)
    return (ps, float(sp.chords([(start, stop, ps)])[0]),
            float(sp.speeds(ix, ix * 0 + start, ix * 0 + stop)[0]))


def _ratio(gap: float, pseudo: float, floor: float) -> float:
    if not (np.isfinite(gap) and np.isfinite(pseudo)):
        return 1.0
    return (gap + floor) / (pseudo + floor)


def expected_errors(
    masked: Motion,
    wrote: NDArray[np.bool_],
    method: Any,
    /,
    *,
    constrain: bool = True,
    lengths: NDArray[np.float64] | None = None,
    stats: LengthStats | None = None,
    per_side: int | None = None,
    source: Motion | None = None,
) -> list[dict[str, Any]]:
    """Expected error of every filled run, measured by filling pseudo-gaps cut beside it.

    For each run of ``wrote`` (joint ``j``, frames ``a .. b-1``, ``m = b - a``) the same-length
    spans shifted by ``k * (m + 4)`` frames before and after it (``k = 1 .. per_side``) are hidden
    when they (and their two edge frames) are observed for that joint
    (:func:`skelfix.filling.auto.pseudo_spans`); a run with none gets the shorter ones of
    :func:`skelfix.filling.auto.fallback_spans` (3/4, else 1/2 of its length). Because the shift
    depends only on the length, joints that lost the same frames (a limb chain) get pseudo-gaps
    that hide the same frames too. All pseudo-gaps are filled with ``method`` in one call (the
    real gaps stay missing, as they
    are during the real fill), the bone-length constraint is applied when ``constrain`` (with the
    real pass's ``lengths`` and ``stats``), and the mean 3-D distance to the hidden truth over
    each pseudo-gap is its error (:func:`pseudo_gap_errors`). The run's expected error is the mean
    of its pseudo-gaps' errors, each multiplied by ``sqrt(chord ratio * speed ratio)`` of the gap
    against that pseudo-gap (:func:`span_difficulty`, measured on ``masked``; a ratio that cannot
    be measured counts as 1).

    Parameters
    ----------
    masked
        The motion the fill saw (NaN where masked or missing).
    wrote
        ``(n_frames, n_joints)`` samples the real fill wrote.
    method
        The :class:`~skelfix.filling.FillMethod` instance used.
    constrain
        Apply :func:`skelfix.constrain.bone_lengths` to the pseudo-gap fills as :func:`repair` does.
    lengths
        Calibrated bone lengths for the constraint (default: from ``masked``'s observed samples).
    stats
        Bone-length statistics for the constraint (:func:`skelfix.constrain.length_stats`;
        default: measured on the pseudo-gap fill).
    per_side
        Pseudo-gaps on each side of a gap. Default: :data:`PER_SIDE` for a method run on them, as
        many as a method that hands its own fills over holds (``average``: :data:`OWN_PER_SIDE`,
        2 with ``pseudo_rings=2``); more than it holds runs the method on them.
    source
        The motion ``masked`` was made from by setting samples to NaN (:func:`skelfix.detect.mask`),
        for a caller that made ``masked`` for this call alone: the pseudo-gaps are then hidden in
        ``masked``'s own positions array (no copy of a long take), the hidden values are read from
        ``source``, and the array is put back as it was. The result is the same.

    Returns
    -------
    list of dict
        One per filled run, in joint then time order: ``{"joint" (index), "start", "stop",
        "expected_error_mm", "expected_error_from", "n_pseudo_gaps"}``. ``expected_error_from`` is
        ``"pseudo-gaps beside it"`` (its own pseudo-gaps), ``"shorter pseudo-gaps beside it"``
        (no room for its length one length away), ``"similar gaps"`` (no room beside it even for
        those: the median over pseudo-gaps of the same joint with 0.5-2x its length, else of any
        joint) or ``None`` with ``expected_error_mm`` None when nothing comparable was measured.
    """
    return combine_parts(expected_error_parts(masked, wrote, method, constrain=constrain,
                                              lengths=lengths, stats=stats, per_side=per_side,
                                              source=source))


def expected_error_parts(
    masked: Motion,
    wrote: NDArray[np.bool_],
    method: Any,
    /,
    *,
    constrain: bool = True,
    lengths: NDArray[np.float64] | None = None,
    stats: LengthStats | None = None,
    per_side: int | None = None,
    source: Motion | None = None,
) -> list[dict[str, Any]]:
    """What :func:`expected_errors` combines, per filled run: ``{"joint", "start", "stop",
    "pseudo": [(start, stop, error_m, difficulty_ratio), ...], "similar": error_m or None}``
    (``difficulty_ratio`` of the gap against that pseudo-gap, see :func:`expected_errors`;
    ``similar`` only for a run without pseudo-gaps). Same arguments as :func:`expected_errors`."""
    gaps_, errors = pseudo_gap_errors(masked, wrote, method, constrain=constrain, lengths=lengths,
                                      stats=stats, per_side=per_side, source=source)
    measured = [(j, pb - pa, e) for (j, _a, _b), es in zip(gaps_, errors, strict=True)
                for pa, pb, e in es]
    views = _Spans(masked.positions, masked.time, masked.skeleton.parents)
    mj = np.array([t[0] for t in measured], dtype=np.int64)
    ml = np.array([t[1] for t in measured], dtype=np.int64)
    me = np.array([t[2] for t in measured], dtype=np.float64)
    similar: dict[tuple[int, int], float | None] = {}

    def like(j: int, m: int) -> float | None:
        if (j, m) not in similar:
            near = (ml >= 0.5 * m) & (ml <= 2 * m)
            mine = near & (mj == j)
            sel = mine if mine.any() else near
            similar[(j, m)] = float(np.median(me[sel])) if sel.any() else None
        return similar[(j, m)]

    # the difficulty of every gap and of each of its pseudo-gaps, measured with the gap's partners
    spans: list[tuple[int, int, list[int]]] = []
    owner: list[int] = []
    for i, ((j, a, b), es) in enumerate(zip(gaps_, errors, strict=True)):
        if es:
            ps = views.partners(j, a, b)
            spans += [(a, b, ps)] + [(pa, pb, ps) for pa, pb, _e in es]
            owner += [i] * (1 + len(es))
    chord = views.chords(spans)
    sj = np.array([gaps_[i][0] for i in owner], dtype=np.intp)
    speed = views.speeds(sj, np.array([sp[0] for sp in spans], dtype=np.intp),
                         np.array([sp[1] for sp in spans], dtype=np.intp))
    first = {i: k for k, i in reversed(list(enumerate(owner)))}
    noise = views.noise()
    dt = float(np.median(np.diff(views.t))) if views.t.size > 1 else 1.0
    out: list[dict[str, Any]] = []
    for i, ((j, a, b), es) in enumerate(zip(gaps_, errors, strict=True)):
        part: dict[str, Any] = {"joint": j, "start": a, "stop": b, "pseudo": [], "similar": None}
        if es:
            k = first[i]
            ps = spans[k][2]
            # the floors: what the take's noise makes of each measure (the distance of a noisy
            # sample from the mid-point of its two neighbours, sqrt(1.5) times the noise, for the
            # partners' chord; a frame step's, sqrt(2) times, per frame for the joint's speed);
            # below them a difference in difficulty is not measured (the constants are a last
            # resort: a still or noiseless take)
            c_noise = float(np.sqrt(1.5) * np.mean(noise[ps])) if ps else float("nan")
            s_noise = float(np.sqrt(2.0) * noise[j] / dt)
            cf = max(c_noise, _CHORD_FLOOR) if np.isfinite(c_noise) else _CHORD_FLOOR
            sf = max(s_noise, _SPEED_FLOOR) if np.isfinite(s_noise) else _SPEED_FLOOR
            part["pseudo"] = [
                (pa, pb, e, float(np.sqrt(_ratio(chord[k], chord[k + 1 + q], cf)
                                          * _ratio(speed[k], speed[k + 1 + q], sf))))
                for q, (pa, pb, e) in enumerate(es)]
            part["measures"] = {
                "chord": [float(chord[k + q]) for q in range(1 + len(es))],
                "speed": [float(speed[k + q]) for q in range(1 + len(es))],
                "chord_noise": c_noise, "speed_noise": s_noise}
        else:
            part["similar"] = like(j, b - a)
        out.append(part)
    return out


def combine_parts(parts: list[dict[str, Any]], /) -> list[dict[str, Any]]:
    """The entries of :func:`expected_errors` from :func:`expected_error_parts`."""
    out: list[dict[str, Any]] = []
    for p in parts:
        j, a, b, es = p["joint"], p["start"], p["stop"], p["pseudo"]
        src: str | None = "pseudo-gaps beside it"
        if es:
            if any(pb - pa < b - a for pa, pb, _e, _r in es):
                src = "shorter pseudo-gaps beside it"
            # each pseudo-gap's error, rescaled by how much harder the gap looks than it
            v: float | None = float(np.mean([e * r for _pa, _pb, e, r in es]))
        else:
            v = p["similar"]
            src = "similar gaps" if v is not None else None
        out.append({"joint": j, "start": a, "stop": b,
                    "expected_error_mm": None if v is None else round(1000.0 * v, 2),
                    "expected_error_from": src, "n_pseudo_gaps": len(es)})
    return out
