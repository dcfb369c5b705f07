"""Neighbour-based fills: ``pattern`` (one donor joint) and ``rigid`` (a rigid body of three).

These are the neighbour fills of the optical motion-capture packages (Vicon Nexus "Pattern fill"
and "Rigid body fill", Qualisys Track Manager "Relational" / "Rigid body" fill), applied to
skeleton joints instead of markers:

* **pattern**: inside the gap the target follows the donor's trajectory, offset so it meets the
  target at both edges; the offset is interpolated linearly in time between its values at the last
  frame before and the first frame after the gap.
* **rigid**: the target is carried by the rigid motion of three donors. For each gap frame the
  least-squares rotation and translation (Kabsch 1976 / Arun, Huang & Blostein 1987) that takes
  the donors from the edge frame to that frame is applied to the target's position at the edge;
  the estimates from the frame before and the frame after the gap are blended linearly in time.

The packages let the user pick the donors; here they are chosen automatically for each gap as
the joints known throughout the gap and at both edges whose distance to the target varied least
over the ``context_s`` seconds around it (the most rigidly attached neighbours).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..skeleton import Skeleton
from . import register
from ._base import FillMethod, Gap, gaps

__all__ = ["Pattern", "Rigid", "rank_donors", "kabsch", "check_context"]


def rank_donors(positions: NDArray[np.float64], time: NDArray[np.float64], g: Gap, /, *,
                context_s: float, min_frames: int = 3) -> list[int]:
    """Donor candidates for gap ``g``, most rigidly attached to the target first.

    A candidate is known on every frame from ``g.start - 1`` to ``g.stop`` (the gap and its edges);
    it is ranked by the standard deviation of its distance to the target over the frames within
    ``context_s`` of the gap where both are known (at least ``min_frames`` of them).
    """
    n = positions.shape[0]
    a, b = g.start - 1, g.stop
    if a < 0 or b >= n:
        return []
    cand = np.flatnonzero(~np.isnan(positions[a:b + 1, :, 0]).any(axis=0))
    cand = cand[cand != g.joint]
    if cand.size == 0:
        return []
    lo = int(np.searchsorted(time, time[a] - context_s))
    hi = int(np.searchsorted(time, time[b] + context_s, side="right"))
    known = ~np.isnan(positions[lo:hi, :, 0])   # the window only: a long take is not rescanned per gap
    tgt = positions[lo:hi, g.joint]
    ok_t = known[:, g.joint]
    v = positions[lo:hi][:, cand] - tgt[:, None]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    d = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)   # np.linalg.norm(v, axis=2), without its slow reduction over 3
    ok = ok_t[:, None] & known[:, cand]
    cnt = ok.sum(axis=0)
    dd = np.where(ok, d, 0.0)
    mean = dd.sum(axis=0) / np.maximum(cnt, 1)
    var = (np.where(ok, (d - mean) ** 2, 0.0)).sum(axis=0) / np.maximum(cnt, 1)
    good = cnt >= min_frames
    order = np.lexsort((mean[good], var[good]))
    return [int(c) for c in cand[good][order]]


def kabsch(src: NDArray[np.float64], dst: NDArray[np.float64], /) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rotation ``R`` and translation ``t`` minimising ``|R @ src_i + t - dst_i|`` (``(k, 3)`` each).

    Batched: ``src``/``dst`` may be ``(m, k, 3)``, giving ``(m, 3, 3)`` and ``(m, 3)``.
    """
    sc, dc = src.mean(axis=-2, keepdims=True), dst.mean(axis=-2, keepdims=True)
    h = np.swapaxes(src - sc, -1, -2) @ (dst - dc)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    dm = np.zeros(h.shape)
    dm[..., 0, 0] = 1.0
    dm[..., 1, 1] = 1.0
    dm[..., 2, 2] = d
    r = np.swapaxes(vt, -1, -2) @ dm @ np.swapaxes(u, -1, -2)
    t = dc[..., 0, :] - (r @ sc[..., 0, :, None])[..., 0]
    return r, t


def check_context(func: str, value: float) -> None:
    """Refuse a ``context_s`` that is not a float > 0, naming ``func`` (shared by the donor-based fills)."""
    check_param(func, "context_s", value, isinstance(value, (int, float)) and not isinstance(value, bool)
                and np.isfinite(value) and value > 0, "a float > 0")


@register
@dataclass(frozen=True, kw_only=True)
class Pattern(FillMethod):
    """Donor-joint pattern fill (Vicon/Qualisys style), donor chosen per gap.

    Parameters
    ----------
    context_s
        Seconds on each side of a gap over which donors are ranked.

    Notes
    -----
    A gap with no joint known throughout it and at its edges stays NaN.
    """

    name = "pattern"
    summary = "follow the most rigidly attached donor joint, offset to meet both edges"
    context_s: float = 2.0

    def validate(self) -> None:
        check_context("pattern", self.context_s)

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        src = np.array(positions, copy=True)
        out = positions
        for g in gaps(fillable):
            donors = rank_donors(src, time, g, context_s=self.context_s)
            if not donors:
                continue
            d = donors[0]
            a, b = g.start - 1, g.stop
            o0 = src[a, g.joint] - src[a, d]
            o1 = src[b, g.joint] - src[b, d]
            w = ((time[g.start:g.stop] - time[a]) / (time[b] - time[a]))[:, None]
            out[g.start:g.stop, g.joint] = src[g.start:g.stop, d] + (1 - w) * o0 + w * o1
        return out


@register
@dataclass(frozen=True, kw_only=True)
class Rigid(FillMethod):
    """Rigid-body fill from three neighbouring joints (Vicon/Qualisys style).

    Parameters
    ----------
    context_s
        Seconds on each side of a gap over which donors are ranked.
    n_donors
        Donor joints forming the rigid body (at least 3).

    Notes
    -----
    Donors that are (nearly) collinear are skipped in favour of the next-ranked joint. A gap with
    fewer than ``n_donors`` usable joints stays NaN.
    """

    name = "rigid"
    summary = "carry the joint with the rigid motion of its three most rigidly attached neighbours"
    context_s: float = 2.0
    n_donors: int = 3

    def validate(self) -> None:
        check_context("rigid", self.context_s)
        check_param("rigid", "n_donors", self.n_donors, isinstance(self.n_donors, int)
                    and not isinstance(self.n_donors, bool) and self.n_donors >= 3, "an int >= 3")

    def pick_donors(self, src: NDArray[np.float64], donors: list[int], frame: int) -> list[int]:
        """The first ``n_donors`` of the ranked ``donors`` that are not collinear (within 1 mm) in ``frame``."""
        chosen: list[int] = []
        for d in donors:
            trial = [*chosen, d]
            if len(trial) >= 3:
                p = src[frame, trial]
                s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
                if s[1] < 0.01 * max(s[0], 1e-12) or s[1] < 1e-3:  # collinear (within 1 mm)
                    continue
            chosen.append(d)
            if len(chosen) == self.n_donors:
                break
        return chosen

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        src = np.array(positions, copy=True)
        out = positions
        # the donors of each gap, then one batched Kabsch over every gap frame of every gap (the
        # same per-frame solve as one call per gap and edge, without its per-call overhead)
        rows: list[NDArray[np.int64]] = []
        sets: list[list[int]] = []
        spans: list[Gap] = []
        for g in gaps(fillable):
            donors = self.pick_donors(src, rank_donors(src, time, g, context_s=self.context_s), g.start - 1)
            if len(donors) < self.n_donors:
                continue
            spans.append(g)
            sets.append(donors)
            rows.append(np.arange(g.start, g.stop))
        if not spans:
            return out
        length = np.array([g.stop - g.start for g in spans])
        f = np.concatenate(rows)                                  # every gap frame
        dn = np.repeat(np.array(sets, dtype=np.int64), length, axis=0)   # its gap's donors
        tj = np.repeat(np.array([g.joint for g in spans], dtype=np.int64), length)
        ga = np.repeat(np.array([g.start - 1 for g in spans], dtype=np.int64), length)
        gb = np.repeat(np.array([g.stop for g in spans], dtype=np.int64), length)
        cur = src[f[:, None], dn]
        est = []
        for ref in (ga, gb):
            r, t = kabsch(src[ref[:, None], dn], cur)
            est.append((r @ src[ref, tj][:, :, None])[..., 0] + t)
        w = ((time[f] - time[ga]) / (time[gb] - time[ga]))[:, None]
        out[f, tj] = (1 - w) * est[0] + w * est[1]
        return out
