"""The expected error of every span :func:`skelfix.repair` fills: what it writes, constraint included.

The fill method that filled the real gaps fills *pseudo-gaps* once more: same-joint, same-length
stretches of observed data cut beside each gap (:func:`skelfix.filling.auto.pseudo_spans`), with
the real gaps missing as they were. The same bone-length constraint stage the repair runs is
applied to those fills, with the length statistics the repair measured on the take
(:func:`skelfix.constrain.length_stats`, passed in, not measured twice), and the 3-D error of each
pseudo-gap against the hidden samples is one measurement of what the method does to this joint,
for this length, in this part of the take.

Pseudo-gaps are the same length and the same joint, but not the same motion: a gap in a fast kick
is harder than the slow stretch beside it. Each pseudo-gap's error is therefore rescaled by how much
harder the gap's span looks than the pseudo-gap's, measured on what is observed in both
(:func:`span_difficulty`): the joints nearest to the gap's joint in the skeleton that are observed
throughout the gap (how far their motion departs from the straight line between the span's edges),
and the gap's joint itself at the span's edges (its speed there). The error is taken as
proportional to the difficulty, and the difficulty ratio as the geometric mean of those two ratios,
each an imperfect view of the same thing; nothing is fitted. The gap's expected error is the mean
of its rescaled pseudo-gap errors.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._errors import check_param
from .constrain import LengthStats, bone_lengths
from .filling.auto import pseudo_spans
from .motion import Motion

__all__ = ["expected_errors", "pseudo_gap_errors", "span_difficulty", "PER_SIDE"]

#: pseudo-gaps cut on each side of a gap (``k * (length + MARGIN)`` frames away, ``k = 1 ..``)
PER_SIDE = 1
#: floors of the two difficulty measures (m, m/s): below the noise of any tracker, they keep a
#: still span from dividing by zero
_CHORD_FLOOR = 1e-4
_SPEED_FLOOR = 1e-2


def pseudo_gap_errors(
    masked: Motion,
    wrote: NDArray[np.bool_],
    method: Any,
    /,
    *,
    constrain: bool = True,
    lengths: NDArray[np.float64] | None = None,
    stats: LengthStats | None = None,
    per_side: int = PER_SIDE,
) -> tuple[list[tuple[int, int, int]], list[list[tuple[int, int, float]]]]:
    """The pseudo-gaps of every filled run and the error (m) ``method`` makes on each.

    Returns ``(gaps, errors)``: ``gaps[i] = (joint, start, stop)`` one per run of ``wrote`` (joint
    then time order) and ``errors[i]`` a list of ``(start, stop, error)`` of its measured
    pseudo-gaps (mean 3-D distance to the hidden samples over the span, after the constraint when
    ``constrain``). Pseudo-gaps of all gaps are filled in one call.
    """
    check_param("pseudo_gap_errors", "per_side", per_side,
                isinstance(per_side, int) and not isinstance(per_side, bool) and per_side >= 1,
                "an int >= 1")
    pos = np.asarray(masked.positions)
    n, nj = pos.shape[:2]
    gaps_, spans, pseudo = pseudo_spans(~np.isnan(pos[..., 0]), np.asarray(wrote, dtype=bool),
                                        per_side)
    err_frame = np.full((n, nj), np.nan)
    if pseudo.any():
        # (memory: at most three take-sized arrays beside ``pos`` at any time, see docs/benchmarks.md)
        hid = np.array(pos, copy=True)
        hid[pseudo] = np.nan
        est = np.asarray(method.fill_array(np.array(hid, copy=True), masked.time,
                                           fillable=pseudo, skeleton=masked.skeleton),
                         dtype=np.float64)
        ok = pseudo & np.isfinite(est).all(axis=2)
        if constrain and ok.any():
            if not est.flags.writeable or not est.flags.owndata:
                est = est.copy()
            np.copyto(est, hid, where=~ok[..., None])
            del hid
            est.setflags(write=False)
            tmp = masked.replace(positions=est, filled=np.asarray(masked.filled) | ok,
                                 op="pseudo_fill", params={})
            del est
            est = np.asarray(bone_lengths(tmp, lengths=lengths, stats=stats).positions)
            del tmp
        err_frame[ok] = np.linalg.norm(est[ok] - pos[ok], axis=1)
    # per joint, contiguous; cumulative count of unmeasured frames (a span is complete when 0)
    err_t = np.ascontiguousarray(err_frame.T)
    n_bad = np.zeros((nj, n + 1), dtype=np.int64)
    np.cumsum(~np.isfinite(err_t), axis=1, out=n_bad[:, 1:])
    errors: list[list[tuple[int, int, float]]] = []
    for (j, _a, _b), mine in zip(gaps_, spans, strict=True):
        es = []
        for pa, pb in mine:
            if n_bad[j, pb] == n_bad[j, pa]:
                e = err_t[j, pa:pb]
                es.append((pa, pb, float(e.sum() / e.size)))   # = e.mean()
        errors.append(es)
    return gaps_, errors


class _Spans:
    """Observed-data views of spans of one take (what :func:`span_difficulty` measures)."""

    def __init__(self, positions: NDArray[np.float64], time: NDArray[np.float64],
                 parents: Any) -> None:
        self.pos = np.asarray(positions, dtype=np.float64)
        self.t = np.asarray(time, dtype=np.float64)
        n, nj = self.pos.shape[:2]
        fin = np.isfinite(self.pos[..., 0])
        self.csum = np.zeros((n + 1, nj), dtype=np.int64)
        np.cumsum(fin, axis=0, out=self.csum[1:])
        self.adj: list[list[int]] = [[] for _ in range(nj)]
        for c, p in enumerate(parents):
            if p >= 0:
                self.adj[c].append(int(p))
                self.adj[int(p)].append(c)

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

    def chord(self, joints: list[int], a: int, b: int) -> float:
        """Mean distance of ``joints`` over ``a .. b-1`` from the straight line between their
        positions at the edge frames (NaN when not all known)."""
        if not joints or not all(self.observed(u, a - 1, b) for u in joints):
            return float("nan")
        t = self.t
        w = ((t[a:b] - t[a - 1]) / (t[b] - t[a - 1]))[:, None, None]
        x = self.pos[:, joints]
        line = x[a - 1][None] * (1.0 - w) + x[b][None] * w
        return float(np.linalg.norm(x[a:b] - line, axis=2).mean())

    def speed(self, j: int, a: int, b: int) -> float:
        """Mean speed of joint ``j`` over the known frame steps just outside ``a .. b-1``."""
        v = []
        for i0, i1 in ((a - 2, a - 1), (b, b + 1)):
            if self.observed(j, i0, i1):
                d = np.linalg.norm(self.pos[i1, j] - self.pos[i0, j])
                v.append(float(d / (self.t[i1] - self.t[i0])))
        return float(np.mean(v)) if v else float("nan")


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
    return ps, sp.chord(ps, start, stop), sp.speed(joint, start, stop)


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
    per_side: int = PER_SIDE,
) -> list[dict[str, Any]]:
    """Expected error of every filled run, measured by filling pseudo-gaps cut beside it.

    For each run of ``wrote`` (joint ``j``, frames ``a .. b-1``, ``m = b - a``) the same-length
    spans shifted by ``k * (m + 4)`` frames before and after it (``k = 1 .. per_side``) are hidden
    when they (and their two edge frames) are observed for that joint
    (:func:`skelfix.filling.auto.pseudo_spans`). Because the shift depends only on the length,
    joints that lost the same frames (a limb chain) get pseudo-gaps that hide the same frames too.
    All pseudo-gaps are filled with ``method`` in one call (the real gaps stay missing, as they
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
        Pseudo-gaps on each side of a gap (default :data:`PER_SIDE`).

    Returns
    -------
    list of dict
        One per filled run, in joint then time order: ``{"joint" (index), "start", "stop",
        "expected_error_mm", "expected_error_from", "n_pseudo_gaps"}``. ``expected_error_from`` is
        ``"pseudo-gaps beside it"`` (its own pseudo-gaps), ``"similar gaps"`` (no room beside it:
        the median over pseudo-gaps of the same joint with 0.5-2x its length, else of any
        joint) or ``None`` with ``expected_error_mm`` None when nothing comparable was measured.
    """
    gaps_, errors = pseudo_gap_errors(masked, wrote, method, constrain=constrain, lengths=lengths,
                                      stats=stats, per_side=per_side)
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

    out: list[dict[str, Any]] = []
    for (j, a, b), es in zip(gaps_, errors, strict=True):
        src: str | None = "pseudo-gaps beside it"
        if es:
            # each pseudo-gap's error, rescaled by how much harder the gap looks than it
            # (the geometric mean of the two difficulty ratios: error taken as proportional)
            ps = views.partners(j, a, b)
            chord, speed = views.chord(ps, a, b), views.speed(j, a, b)
            v: float | None = float(np.mean([
                e * np.sqrt(_ratio(chord, views.chord(ps, pa, pb), _CHORD_FLOOR)
                            * _ratio(speed, views.speed(j, pa, pb), _SPEED_FLOOR))
                for pa, pb, e in es]))
        else:
            v = like(j, b - a)
            src = "similar gaps" if v is not None else None
        out.append({"joint": j, "start": a, "stop": b,
                    "expected_error_mm": None if v is None else round(1000.0 * v, 2),
                    "expected_error_from": src, "n_pseudo_gaps": len(es)})
    return out
