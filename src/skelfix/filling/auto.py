"""``auto``: per gap, the candidate method that did best on pseudo-gaps cut beside that gap.

The DESIGN's ``auto`` method. Every candidate method from the registry fills the real gaps (one
call each) and, in a second call, same-length stretches of observed data hidden beside every gap
(:func:`pseudo_spans`: shifted by the gap's length plus :data:`MARGIN` frames before and after, so
the joints of a limb chain that lost the same frames get pseudo-gaps that hide the same frames).
Each gap then takes the candidates' estimates weighted by 1/error^2 of their pseudo-gap errors
(``choose="blend"``) or the single best one (``choose="best"``); a gap without room for a
pseudo-gap takes the first candidate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..flags import runs
from ..skeleton import Skeleton
from . import get_method, methods, register
from ._base import FillMethod

__all__ = ["Auto", "pseudo_spans", "fallback_spans", "MARGIN"]

#: observed frames kept between a gap and the pseudo-gaps cut beside it
MARGIN = 4


def pseudo_spans(observed: NDArray[np.bool_], fillable: NDArray[np.bool_], /, per_side: int = 1
                 ) -> tuple[list[tuple[int, int, int]], list[list[tuple[int, int]]], NDArray[np.bool_]]:
    """The gaps of ``fillable`` and, for each, its pseudo-gaps (observed spans beside it).

    Returns ``(gaps, spans, mask)``: ``gaps[i] = (joint, start, stop)``, ``spans[i]`` the up to
    ``2 * per_side`` ``(start, stop)`` pseudo-gaps of gap ``i`` (same joint, same length, shifted by
    ``k * (length + MARGIN)`` for ``k = 1 .. per_side`` each way; the span and its two edge frames
    observed), and the union of all of them as an ``(n_frames, n_joints)`` mask.
    """
    n, nj = observed.shape
    csum = np.vstack([np.zeros((1, nj), dtype=np.int64), np.cumsum(observed, axis=0)])
    gaps_: list[tuple[int, int, int]] = []
    spans: list[list[tuple[int, int]]] = []
    mask = np.zeros((n, nj), dtype=bool)
    for j in map(int, np.flatnonzero(fillable.any(axis=0))):
        for a, b in runs(fillable[:, j]):
            m = b - a
            s = m + MARGIN
            mine = []
            for pa in [a + sign * k * s for k in range(1, per_side + 1) for sign in (-1, 1)]:
                pb = pa + m
                lo, hi = pa - 1, pb + 1
                if lo >= 0 and hi <= n - 1 and csum[hi + 1, j] - csum[lo, j] == hi + 1 - lo:
                    mine.append((pa, pb))
                    mask[pa:pb, j] = True
            gaps_.append((j, a, b))
            spans.append(mine)
    return gaps_, spans, mask


def fallback_spans(observed: NDArray[np.bool_], j: int, a: int, b: int,
                    csum: NDArray[np.int64]) -> list[tuple[int, int]]:
    """Shorter pseudo-gaps (3/4, then 1/2 of the gap's length, at least 3 frames) beside gap
    ``a:b`` (frames a to b - 1) of joint ``j`` that has no same-length one (:func:`pseudo_spans`), ``MARGIN``
    frames from it, the span and its two edge frames observed; ``csum`` is the cumulative count of
    ``observed`` with a leading row of zeros. Used by ``average`` and the expected error."""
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



@register
@dataclass(frozen=True, kw_only=True)
class Auto(FillMethod):
    """Per gap, the candidates blended (or picked) by their error on pseudo-gaps beside it.

    Parameters
    ----------
    candidates
        Registered method names (not ``auto``); the first is the fallback.
    choose
        ``"blend"`` (weights 1/error^power, default) or ``"best"``.
    per
        ``"joint"``: each joint's gap weighs the candidates by its own pseudo-gap errors;
        ``"group"``: by the mean over every joint that lost the same frames (a limb chain).
    power
        Exponent of the blend weights.
    pseudo_per_side
        Pseudo-gaps cut on each side of a gap (1 = just before and just after; 2 adds the next
        stretch of the same length further out). They are filled in one call per candidate, so
        pseudo-gaps of neighbouring gaps may merge (a harder, longer pseudo-gap).
    """

    name = "auto"
    summary = "per gap, the registered methods blended by their error on pseudo-gaps beside it"
    needs_hierarchy = True

    candidates: tuple[str, ...] = ("dsra", "pchip", "kalman")
    choose: Literal["blend", "best"] = "blend"
    per: Literal["joint", "group"] = "joint"
    power: float = 2.0
    pseudo_per_side: int = 1

    def validate(self) -> None:
        known = set(methods()) - {"auto"}
        check_param("auto", "candidates", self.candidates,
                    isinstance(self.candidates, tuple) and len(self.candidates) > 0
                    and all(c in known for c in self.candidates),
                    f"a non-empty tuple of names from {sorted(known)}")
        check_param("auto", "choose", self.choose, self.choose in ("blend", "best"),
                    "'blend' or 'best'")
        check_param("auto", "pseudo_per_side", self.pseudo_per_side,
                    isinstance(self.pseudo_per_side, int) and not isinstance(self.pseudo_per_side, bool)
                    and 1 <= self.pseudo_per_side <= 4, "an int in 1..4")
        check_param("auto", "per", self.per, self.per in ("joint", "group"), "'joint' or 'group'")
        p = self.power
        check_param("auto", "power", p, isinstance(p, (int, float)) and not isinstance(p, bool)
                    and np.isfinite(p) and p > 0, "a float > 0")

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        pos = np.asarray(positions, dtype=np.float64)
        obs = ~np.isnan(pos[..., 0])
        gaps_, spans, pmask = pseudo_spans(obs, fillable, self.pseudo_per_side)
        hid = np.where(pmask[..., None], np.nan, pos)
        real, err = [], []
        for c in self.candidates:
            fm = get_method(c)
            real.append(np.asarray(fm.fill_array(np.array(pos, copy=True), time, fillable=fillable,
                                                 skeleton=skeleton), dtype=np.float64))
            if pmask.any():
                est = np.asarray(fm.fill_array(np.array(hid, copy=True), time, fillable=pmask,
                                               skeleton=skeleton), dtype=np.float64)
                err.append(np.linalg.norm(est - pos, axis=2))
            else:
                err.append(np.full(obs.shape, np.nan))
        out = np.array(real[0], copy=True)
        ne = len(self.candidates)
        gerr: dict[tuple[int, int], list[NDArray[np.float64]]] = {}
        per_gap = []
        for (j, _a, _b), mine in zip(gaps_, spans, strict=True):
            e = np.array([np.mean([err[k][pa:pb, j].mean() for pa, pb in mine]) if mine else np.nan
                          for k in range(ne)])
            per_gap.append(e)
            if mine:
                gerr.setdefault((_a, _b), []).append(e)
        for (j, a, b), e0 in zip(gaps_, per_gap, strict=True):
            e = e0
            if self.per == "group" and (a, b) in gerr:
                e = np.mean(gerr[(a, b)], axis=0)
            ok = np.isfinite(e) & np.array([np.isfinite(r[a:b, j]).all() for r in real])
            if not ok.any():
                continue
            if self.choose == "best":
                w = np.where(ok & (e == np.min(np.where(ok, e, np.inf))), 1.0, 0.0)
            else:
                w = np.where(ok, 1.0 / (np.where(ok, e, 1.0) ** self.power + 1e-12), 0.0)
            w = w / w.sum()
            out[a:b, j] = sum(w[k] * real[k][a:b, j] for k in range(len(real)) if w[k] > 0)
        return out
