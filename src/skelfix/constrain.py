"""Constraint stage: plausible bone lengths in filled frames without moving observed joints.

This runs after filling and before smoothing. It works on any fill method's output. Each bone with
a filled end gets a target length per frame (:func:`length_targets`): the lengths observed at the
span's edges, interpolated, relaxing toward the subject's calibrated length only in gaps long
against the time over which that bone's observed length stays correlated, so that a filled joint
meets its observed neighbours without a step (a tracker's bone lengths drift with the pose; putting
a filled joint at the calibrated length while the observed frames beside it keep the drifted one
puts a jump into the motion at both edges). Each filled joint is then moved, root outward, to the
nearest point that has the target length to its parent
(which is observed or already corrected) and, when one of its children is an observed sample in
that frame, the calibrated length to that child too (the nearest point on the circle where the two
spheres meet; with several observed children, a least-squares compromise of all those lengths,
found by averaged projections onto the spheres). ``targets="calibrated"`` projects onto the
calibrated lengths instead (the stage as it was). Observed samples, and samples that are not marked
``filled``, are never changed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ._errors import ParameterError, check_param
from .motion import Motion, observed_mask
from .skeleton import Skeleton

__all__ = ["bone_lengths", "constrain_array", "length_targets", "length_stats", "LengthStats",
           "project_bone_lengths", "TARGETS", "unfilled_lengths"]

#: what the filled bones are projected onto (see :func:`bone_lengths`)
TARGETS: tuple[str, ...] = ("edges", "calibrated")

_EPS = 1e-9
#: averaged-projection steps for a joint pinned by several observed children
_ITERATIONS = 30
#: the length statistics of a bone come from at most this many stretches of this many frames
_STAT_CHUNKS = 8
_STAT_FRAMES = 1024
#: half-width of the plausible length interval, in standard deviations of the target (~95 %)
_BAND_SIGMAS = 2.0


def _unit(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n, n[..., 0]


def _any_perpendicular(n: NDArray[np.float64]) -> NDArray[np.float64]:
    ref = np.where(np.abs(n[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    v = np.cross(n, ref)
    return _unit(v)[0]


def _capped(x: NDArray[np.float64], y: NDArray[np.float64],
            cap: NDArray[np.float64]) -> NDArray[np.float64]:
    """``y``, pulled back toward ``x`` so that it lies at most ``cap`` from it."""
    d = y - x
    dn = np.linalg.norm(d, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(dn > cap, cap / np.where(dn > 0, dn, 1.0), 1.0)
    return x + d * scale[:, None]


def _as_frames(lengths: NDArray[np.float64], n: int, nj: int) -> NDArray[np.float64]:
    lf = np.asarray(lengths, dtype=np.float64)
    if lf.ndim == 1:
        return np.broadcast_to(lf, (n, nj))
    return lf


def project_bone_lengths(
    positions: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    tolerance: NDArray[np.float64] | None = None,
    /,
) -> NDArray[np.float64]:
    """Array kernel of :func:`bone_lengths`: move ``movable`` samples onto their target lengths.

    Parameters
    ----------
    positions
        ``(n_frames, n_joints, 3)``; not modified.
    movable
        ``(n_frames, n_joints)`` samples that may move (the filled ones).
    skeleton
        Hierarchy.
    lengths
        ``(n_joints,)`` length of the bone ending at each joint, the same in every frame, or
        ``(n_frames, n_joints)`` a target per frame (:func:`length_targets`). NaN = unknown: the
        joint is left where it is (in that frame).
    tolerance
        ``(n_frames, n_joints)`` half-width of the plausible interval around ``lengths`` (None =
        exact lengths): a bone whose length in the fill is inside ``lengths ± tolerance`` keeps
        it, one outside is moved to the nearest end of the interval.

    Returns
    -------
    ndarray
        A new array; samples not ``movable`` are bit-identical.
    """
    return _project(np.array(positions, dtype=np.float64, copy=True), movable, skeleton, lengths,
                    tolerance)[0]


def _project(
    out: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    tolerance: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], int]:
    """:func:`project_bone_lengths` in place on ``out``; also returns how many samples moved.

    Each joint's samples are written once (root outward, from its parent's corrected position), so
    the values replaced are the input's and the count is the one a comparison with a copy gives.
    """
    n, nj = out.shape[:2]
    n_moved = 0
    lf = _as_frames(lengths, n, nj)
    tol = None if tolerance is None else _as_frames(tolerance, n, nj)

    def goal(r: NDArray[np.float64], rows_: NDArray[np.intp], k: int,
             now: NDArray[np.float64]) -> NDArray[np.float64]:
        if tol is None:
            return r
        w = tol[rows_, k]
        return np.clip(now, r - w, r + w)
    fixed = ~movable & np.isfinite(out[..., 0])
    parents = skeleton.parents
    # children pin in order of their typical length, longest first
    if np.ndim(lengths) == 1:
        typical = np.where(np.isfinite(lf[0]), lf[0], -np.inf) if n else np.full(nj, -np.inf)
    else:
        fin_l = np.isfinite(lf)
        cnt_l = fin_l.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            typical = np.where(cnt_l > 0, np.where(fin_l, lf, 0.0).sum(axis=0) / cnt_l, -np.inf)
    for j in skeleton.order:
        p = parents[j]
        if p < 0 or not np.isfinite(typical[j]):
            continue
        rows = np.flatnonzero(movable[:, j] & np.isfinite(out[:, j, 0]) & np.isfinite(out[:, p, 0])
                              & np.isfinite(lf[:, j]))
        if rows.size == 0:
            continue
        A = out[rows, p]
        x = out[rows, j]
        u, d = _unit(x - A)
        r1 = goal(lf[rows, j], rows, j, d)
        deg = d < _EPS
        if deg.any():
            u[deg] = _any_perpendicular(np.ones((int(deg.sum()), 3)) / np.sqrt(3))
        new = A + r1[:, None] * u
        # observed children pin the joint from the other side as well: with one, the nearest point
        # of the circle where the two spheres meet; with several, that point refined by averaged
        # projections onto every sphere (a least-squares compromise of all the lengths)
        kids = [c for c in skeleton.children[j] if np.isfinite(typical[c])]
        kids.sort(key=lambda c: -typical[c])
        pins = {c: fixed[rows, c] & np.isfinite(lf[rows, c]) for c in kids}
        pinned = np.zeros(rows.size, dtype=bool)
        n_pins = np.zeros(rows.size, dtype=int)
        for c in kids:
            n_pins += pins[c]
        for c in kids:
            sel = pins[c] & ~pinned
            if not sel.any():
                continue
            Aa, Bb, xx = A[sel], out[rows[sel], c], x[sel]
            r1s = r1[sel]
            r2 = goal(lf[rows[sel], c], rows[sel], c, np.linalg.norm(Bb - xx, axis=1))
            nn, dd = _unit(Bb - Aa)
            ok = dd > _EPS
            a = np.where(ok, (dd**2 + r1s**2 - r2**2) / np.where(ok, 2 * dd, 1.0), 0.0)
            h2 = r1s**2 - a**2
            C = Aa + a[:, None] * nn
            v = xx - C
            v = v - (v * nn).sum(axis=1, keepdims=True) * nn
            vu, vn = _unit(v)
            small = vn < _EPS
            if small.any():
                vu[small] = _any_perpendicular(nn[small])
            circ = C + np.sqrt(np.clip(h2, 0.0, None))[:, None] * vu
            # spheres do not meet: the point on the line that shares the error between both bones
            with np.errstate(invalid="ignore", divide="ignore"):
                line = Aa + nn * (dd * r1s / (r1s + r2))[:, None]
            res = np.where((h2 > 0)[:, None], circ, line)
            res = np.where(ok[:, None], res, new[sel])
            # near a straight limb the circle is ill-conditioned (millimetres of length move the
            # joint by centimetres): move at most as far as the two lengths are off
            new[sel] = _capped(xx, res, np.abs(r1s - np.linalg.norm(xx - Aa, axis=1))
                               + np.abs(r2 - np.linalg.norm(Bb - xx, axis=1)))
            pinned |= sel
        multi = np.flatnonzero(n_pins > 1)
        if multi.size:
            anchors = [(A[multi], np.full(multi.size, True), r1[multi])]
            for c in kids:
                Pc = out[rows[multi], c]
                anchors.append((Pc, pins[c][multi],
                                goal(lf[rows[multi], c], rows[multi], c,
                                     np.linalg.norm(Pc - x[multi], axis=1))))
            y = new[multi]
            x0 = x[multi]
            cap = np.zeros(multi.size)
            for P, use, r in anchors:
                cap += np.where(use, np.abs(r - np.linalg.norm(x0 - P, axis=1)), 0.0)
            for _ in range(_ITERATIONS):
                acc = np.zeros_like(y)
                cnt = np.zeros(multi.size)
                for P, use, r in anchors:
                    u_, d_ = _unit(y - P)
                    u_ = np.where((d_ > _EPS)[:, None], u_, 0.0)
                    acc += np.where(use[:, None], P + np.where(use, r, 0.0)[:, None] * u_, 0.0)
                    cnt += use
                y = acc / cnt[:, None]
            new[multi] = _capped(x0, y, cap)
        n_moved += int(((new != x) & ~(np.isnan(new) & np.isnan(x))).any(axis=1).sum())
        out[rows, j] = new
    return out, n_moved


def _stat_rows(n: int) -> NDArray[np.intp]:
    """``(n_stretches, n_frames)`` frames the length statistics use: at most :data:`_STAT_CHUNKS`
    stretches of :data:`_STAT_FRAMES` frames spread over the take (all frames of a short one), so
    a long take costs no more than a few minutes of it."""
    if n <= _STAT_FRAMES:
        return np.arange(n)[None, :]
    k_ch = min(_STAT_CHUNKS, int(np.ceil(n / _STAT_FRAMES)))
    starts = np.round(np.linspace(0, n - _STAT_FRAMES, k_ch)).astype(np.intp)
    return starts[:, None] + np.arange(_STAT_FRAMES)[None, :]


def _lengths_at(pos: NDArray[np.float64], rows: NDArray[np.intp], child: NDArray[np.intp],
                parent: NDArray[np.intp]) -> NDArray[np.float64]:
    """``|pos[rows, child] - pos[rows, parent]|`` (broadcast index arrays)."""
    d = pos[rows, child] - pos[rows, parent]
    return np.sqrt(np.einsum("...k,...k->...", d, d))


def _timescales(series: NDArray[np.float64], mu: NDArray[np.float64],
                max_lag: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Per bone, the correlation time (frames) of its length around ``mu``: an exponential fit.

    ``series`` is ``(n_stretches, n_frames, n_bones)`` (NaN where unknown; pairs are taken within
    each stretch, see :func:`_stat_rows`). The autocorrelation at lags
    ``1 .. max_lag`` (FFT over the known frames, pairs of known frames only) is fitted by
    ``log rho = c - lag / tau`` over the lags before it first drops under 0.1; the intercept ``c``
    absorbs the tracker's frame-to-frame jitter, so the targets stay continuous at the edges.
    ``inf`` where the correlation does not decay (the targets then interpolate the edges) or where
    fewer than 20 frames are known; ``0`` where the length is uncorrelated from one frame to the
    next. Also returns, per bone, the variance of the length around ``mu`` and its structure
    function ``sf[lag] = mean (L[t + lag] - L[t])**2`` over pairs of known frames, lags
    ``0 .. max_lag`` (NaN where fewer than 10 pairs); 0 and NaN where fewer than 20 frames are
    known.
    """
    n, nb = series.shape[1:]
    taus = np.full(nb, np.inf)
    var = np.zeros(nb)
    lag_max = max(min(max_lag, n - 1), 0)
    sf = np.full((lag_max + 1, nb), np.nan)
    if n < 4 or nb == 0:
        return taus, var, sf
    # (stretch, bone, frame): the transforms run along contiguous memory
    x = np.ascontiguousarray(np.moveaxis(series, 2, 1)) - mu[None, :, None]
    w = np.isfinite(x)
    x = np.where(w, x, 0.0)
    size = 1 << int(np.ceil(np.log2(x.shape[2] + lag_max + 1)))
    fx = np.fft.rfft(x, size, axis=2)
    fw = np.fft.rfft(w.astype(np.float64), size, axis=2)
    fx2 = np.fft.rfft(x * x, size, axis=2)
    spec = np.stack([(fx * np.conj(fx)).sum(axis=0).real, (fw * np.conj(fw)).sum(axis=0).real])
    cov, cnt = np.fft.irfft(spec, size, axis=2)[:, :, :lag_max + 1].transpose(0, 2, 1)
    cnt = np.rint(cnt)
    # sum over known pairs of (x[t] - x[t+l])**2 = sum x[t]**2 w[t+l] + w[t] x[t+l]**2 - 2 x x;
    # the second sum is the first one at lag -l
    c = np.fft.irfft((np.conj(fx2) * fw).sum(axis=0), size, axis=1)
    lag_i = np.arange(lag_max + 1)
    sq = (c[:, lag_i] + c[:, (-lag_i) % size]).T - 2 * cov
    with np.errstate(invalid="ignore", divide="ignore"):
        sf = np.where(cnt >= 10, np.clip(sq, 0.0, None) / np.where(cnt >= 10, cnt, 1.0), np.nan)
    sf[0] = 0.0
    lags = np.arange(lag_max + 1, dtype=np.float64)
    for k in range(nb):
        if cnt[0, k] < 20:
            continue
        s2 = cov[0, k] / cnt[0, k]
        if not s2 > 0:
            continue
        var[k] = s2
        good = cnt[1:, k] >= 10
        with np.errstate(invalid="ignore", divide="ignore"):
            rho = np.where(good, cov[1:, k] / np.where(good, cnt[1:, k], 1.0) / s2, np.nan)
        stop = np.flatnonzero(~(rho > 0.1))
        last = int(stop[0]) if stop.size else rho.size
        if last == 0:
            taus[k] = 0.0
            continue
        if last < 2:
            # one usable lag: rho(1) alone, read as exp(-1 / tau)
            taus[k] = 1.0 / max(-np.log(min(rho[0], 0.999)), 1e-9)
            continue
        slope = np.polyfit(lags[1:last + 1], np.log(rho[:last]), 1)[0]
        taus[k] = np.inf if slope >= 0 else max(-1.0 / slope, 0.5)
    return taus, var, sf


@dataclass(frozen=True)
class LengthStats:
    """What :func:`length_targets` measures on a take's observed bone lengths, once per take.

    ``bones`` the joints whose bone (to the parent) has statistics; per bone, ``taus`` the
    correlation time of its length (seconds, :func:`_timescales`), ``var`` its variance around
    the calibrated length and ``sf`` its structure function (lags in frames, ``(n_lags, n_bones)``);
    ``dt`` the frame interval (s). Made by :func:`length_stats`; pass it to :func:`length_targets`
    (or :func:`constrain_array`) to reuse it, e.g. for the pseudo-gap fills of the expected error,
    which see the same take.
    """

    bones: NDArray[np.intp]
    taus: NDArray[np.float64]
    var: NDArray[np.float64]
    sf: NDArray[np.float64]
    dt: float


def length_stats(
    positions: NDArray[np.float64],
    unknown: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    time: NDArray[np.float64] | None = None,
    /,
) -> LengthStats:
    """The bone-length statistics of :func:`length_targets`, measured where no end is ``unknown``.

    ``unknown`` marks the samples whose lengths must not count (the filled ones, and any kept
    tracker guess); NaN samples never count.
    """
    pos = np.asarray(positions, dtype=np.float64)
    n, nj = pos.shape[:2]
    cal = np.asarray(lengths, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    bones = np.array([c for c in range(nj) if parents[c] >= 0 and np.isfinite(cal[c])], dtype=np.intp)
    if n == 0 or bones.size == 0:
        return LengthStats(bones, np.full(bones.size, np.inf), np.zeros(bones.size),
                           np.full((1, bones.size), np.nan), 1.0)
    t = np.arange(n, dtype=np.float64) if time is None else np.asarray(time, dtype=np.float64)
    par = parents[bones]
    unk = np.asarray(unknown, dtype=bool)
    finite = np.isfinite(pos[..., 0])
    known = finite[:, bones] & finite[:, par] & ~unk[:, bones] & ~unk[:, par]
    sr = _stat_rows(n)
    flat = sr.reshape(-1)
    sub = pos if flat.size == n else pos[flat]
    dd = sub[:, bones] - sub[:, par]
    series = np.where(known[flat], np.sqrt(np.einsum("ijk,ijk->ij", dd, dd)),
                      np.nan).reshape(sr.shape[0], sr.shape[1], bones.size)
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    taus, var, sf = _timescales(series, cal[bones], max_lag=min(n // 2, 150))
    return LengthStats(bones, taus * dt, var, sf, dt)


def length_targets(
    positions: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    time: NDArray[np.float64] | None = None,
    /,
    *,
    stats: LengthStats | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per frame, the length each bone with a movable end should have: it follows the gap's edges.

    For each bone and each frame where one of its ends is ``movable`` (and both are known), the
    target is the simple-kriging estimate of the bone's length from the lengths observed at the
    last and the next frame where both ends are fixed (the span's edges), with the calibrated
    length ``lengths`` as the mean and an exponential correlation whose time scale is measured on
    the bone's own observed lengths (:func:`_timescales`): a short gap interpolates the two edge
    lengths, so a filled joint meets its observed neighbours without a step; in a gap long
    against that time scale the target relaxes toward the calibrated length. An edge with no
    fixed frame on that side is left out (one-sided decay toward the calibrated length).

    Parameters
    ----------
    positions, movable, skeleton
        As :func:`project_bone_lengths`.
    lengths
        ``(n_joints,)`` calibrated length of the bone ending at each joint (NaN = unknown).
    time
        ``(n_frames,)`` seconds (default: frame indices); distances to the edges are measured in
        time, so dropped frames count.
    stats
        The bone-length statistics (:func:`length_stats`); default: measured here on the samples
        that are not ``movable``. Pass them to measure once and reuse (the repair measures them on
        its real fill and reuses them for the expected error's pseudo-gap fills).

    The second array is the half-width of the plausible interval around the target: two root mean
    square changes of the bone's observed length over the distance to the nearer edge (its
    structure function, measured on the same motion; at most two standard deviations of the
    length).
    :func:`project_bone_lengths` leaves a filled bone whose length is inside the interval as the
    fill made it, so a good fill is not pulled onto one noisy edge sample (a nearly straight leg
    turns millimetres of length into centimetres of knee position).

    Returns
    -------
    (ndarray, ndarray)
        ``(n_frames, n_joints)`` target and half-width; the calibrated length (and 0) in frames
        where no end of the bone is movable, NaN where the calibrated length is NaN.
    """
    pos = np.asarray(positions, dtype=np.float64)
    n, nj = pos.shape[:2]
    cal = np.asarray(lengths, dtype=np.float64)
    out = np.broadcast_to(cal, (n, nj)).copy()
    band = np.zeros((n, nj))
    if n == 0:
        return out, band
    t = np.arange(n, dtype=np.float64) if time is None else np.asarray(time, dtype=np.float64)
    parents = np.asarray(skeleton.parents)
    bones = np.array([c for c in range(nj) if parents[c] >= 0 and np.isfinite(cal[c])], dtype=np.intp)
    if bones.size == 0:
        return out, band
    par = parents[bones]
    mov = np.asarray(movable, dtype=bool)
    finite = np.isfinite(pos[..., 0])
    both = finite[:, bones] & finite[:, par]
    affected = both & (mov[:, bones] | mov[:, par])
    if not affected.any():
        return out, band
    known = both & ~mov[:, bones] & ~mov[:, par]
    if stats is None:
        stats = length_stats(pos, mov, skeleton, cal, t)
    elif not np.array_equal(stats.bones, bones):
        raise ParameterError(
            "length_targets: stats were measured for other bones (another skeleton or other "
            "calibrated lengths); fix: make them with length_stats on this take and lengths")
    taus, var, sf, dt = stats.taus, stats.var, stats.sf, stats.dt
    idx = np.arange(n)[:, None]
    # per bone, the last and the next frame where both ends are fixed (the span's edges)
    # (one bone at a time: no (n_frames, n_bones) index arrays on a long take)
    rows, k = np.nonzero(affected)
    prev, nxt = np.empty(rows.size, dtype=idx.dtype), np.empty(rows.size, dtype=idx.dtype)
    for kk in np.unique(k):
        sel = np.flatnonzero(k == kk)
        prev[sel] = np.maximum.accumulate(np.where(known[:, kk], idx[:, 0], -1))[rows[sel]]
        nxt[sel] = np.minimum.accumulate(np.where(known[:, kk], idx[:, 0], n)[::-1])[::-1][rows[sel]]
    mu = cal[bones[k]]
    tau = taus[k]
    has_a, has_b = prev >= 0, nxt < n
    pa, nb_ = np.clip(prev, 0, n - 1), np.clip(nxt, 0, n - 1)
    la = np.where(has_a, _lengths_at(pos, pa, bones[k], par[k]), mu) - mu
    lb = np.where(has_b, _lengths_at(pos, nb_, bones[k], par[k]), mu) - mu
    ta = np.where(has_a, t[rows] - t[pa], np.inf)
    tb = np.where(has_b, t[nb_] - t[rows], np.inf)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # exponential correlation over the distance to each edge (tau 0: none; inf: total)
        pos_tau = (tau > 0) & np.isfinite(tau)
        safe = np.where(pos_tau, tau, 1.0)
        ra = np.where(pos_tau, np.exp(-ta / safe), (ta == 0) | np.isinf(tau))
        rb = np.where(pos_tau, np.exp(-tb / safe), (tb == 0) | np.isinf(tau))
        rd = np.where(pos_tau, np.exp(-(ta + tb) / safe), np.isinf(tau))
        den = 1.0 - rd**2
        two = has_a & has_b & (den > 1e-12)
        wa = np.where(two, (ra - rd * rb) / np.where(two, den, 1.0), ra)
        wb = np.where(two, (rb - rd * ra) / np.where(two, den, 1.0), rb)
        # edges so close against tau (or no decay measured) that the kriging system is
        # singular: interpolate between the edges
        lin = has_a & has_b & ~(den > 1e-12)
        wa = np.where(lin, tb / (ta + tb), wa)
        wb = np.where(lin, ta / (ta + tb), wb)
    wa = np.where(has_a, wa, 0.0)
    wb = np.where(has_b, wb, 0.0)
    out[rows, bones[k]] = mu + wa * la + wb * lb
    # how far the length really strays over the distance to the nearer edge (measured on this
    # bone), at most its whole variance
    near = np.rint(np.minimum(ta, tb) / dt)
    lag = np.clip(np.where(np.isfinite(near), near, 0), 0, sf.shape[0] - 1).astype(int)
    got = sf[lag, k]
    spread = np.where((near < sf.shape[0]) & np.isfinite(got), got, var[k])
    band[rows, bones[k]] = _BAND_SIGMAS * np.sqrt(np.minimum(spread, var[k]))
    return out, band


def unfilled_lengths(motion: Motion) -> NDArray[np.float64]:
    """:func:`skelfix.calibrate.bone_lengths` over the observed samples skelfix did not write."""
    pos = motion.positions
    use = observed_mask(motion) & ~np.asarray(motion.filled)
    out = np.full(motion.n_joints, np.nan)
    # one bone at a time (no copy of the positions); the same values, in the same (n, 1) layout,
    # as calibrate.median_bone_lengths on a copy with the other samples set to NaN
    for c, p in enumerate(motion.skeleton.parents):
        if p < 0:
            continue
        col = np.linalg.norm(pos[:, c] - pos[:, p], axis=1)
        col[~(use[:, c] & use[:, p])] = np.nan
        if np.isfinite(col).any():
            out[c] = np.nanmedian(col[:, None], axis=0)[0]
    return out


def bone_lengths(
    motion: Motion,
    /,
    *,
    lengths: NDArray[np.float64] | None = None,
    only_filled: bool = True,
    targets: str = "edges",
    stats: LengthStats | None = None,
    in_place: bool = False,
) -> Motion:
    """Put the filled samples of ``motion`` at plausible bone lengths (see :func:`length_targets`).

    Parameters
    ----------
    motion
        Input (typically the output of :func:`skelfix.fill`); not modified.
    lengths
        ``(n_joints,)`` length (m) of the bone ending at each joint; default: the median over
        the observed samples skelfix did not write (as :func:`skelfix.calibrate.bone_lengths`).
    only_filled
        Only samples marked ``filled`` may move (default and recommended). False lets every sample
        move, observed ones included.
    targets
        ``"edges"`` (default): each filled span's bones follow the lengths observed at its edges,
        relaxing toward ``lengths`` only where the gap is long against the time over which the
        bone's observed length stays correlated (:func:`length_targets`), so the constraint adds
        no step where the span meets observed data. ``"calibrated"``: every filled sample is put
        at ``lengths`` (the stage before skelfix 0.x; steps at the edges where the tracker's
        lengths drift).
    stats
        Bone-length statistics of :func:`length_stats` to reuse (default: measured on ``motion``'s
        samples that are not filled).
    in_place
        Write the result into ``motion``'s own positions array instead of a copy (no second
        take-sized array on a long take). Only for a caller that made ``motion`` itself and holds
        the only reference to it, such as :func:`skelfix.repair` with the fill's fresh output:
        ``motion`` must not be used afterwards. Falls back to a copy when the array is a view.

    Returns
    -------
    Motion
        A new Motion; with ``only_filled=True`` every sample not marked filled is bit-identical.

    Notes
    -----
    Joints are corrected root outward, so a child is placed from its parent's corrected position.
    A filled root has no parent and stays where it is. NaN samples stay NaN.

    Examples
    --------
    >>> import numpy as np
    >>> from skelfix import Motion, Skeleton
    >>> sk = Skeleton.generic("arm", ["shoulder", "elbow"], [-1, 0])
    >>> pos = np.array([[[0, 0, 0], [0.3, 0, 0]], [[0, 0, 0], [0.5, 0, 0]]], float)
    >>> m = Motion(positions=pos, time=[0, 1 / 30], skeleton=sk, filled=[[0, 0], [0, 1]])
    >>> float(bone_lengths(m).positions[1, 1, 0])
    0.3
    """
    check_param("bone_lengths", "only_filled", only_filled, isinstance(only_filled, bool), "a bool")
    check_param("bone_lengths", "targets", targets, targets in TARGETS, f"one of {TARGETS}")
    if lengths is None:
        lengths = unfilled_lengths(motion)
    lengths = np.asarray(lengths, dtype=np.float64)
    check_param("bone_lengths", "lengths", lengths.shape, lengths.shape == (motion.n_joints,),
                f"an array of shape ({motion.n_joints},)")
    filled = np.asarray(motion.filled, dtype=bool)
    movable = filled if only_filled else np.ones(filled.shape, dtype=bool)
    check_param("bone_lengths", "in_place", in_place, isinstance(in_place, bool), "a bool")
    pos = motion.positions
    if in_place and pos.flags.owndata and pos.dtype == np.float64:
        pos.setflags(write=True)   # the caller's own array (see in_place)
    else:
        pos = np.array(pos, dtype=np.float64, copy=True)
    if targets == "edges":
        goal, band = length_targets(pos, movable, motion.skeleton, lengths, motion.time,
                                    stats=stats)
        out, moved = _project(pos, movable, motion.skeleton, goal, band)
        del goal, band
    else:
        out, moved = _project(pos, movable, motion.skeleton, lengths)
    out.setflags(write=False)  # ours alone: the new Motion shares it instead of copying
    return motion.replace(positions=out, op="constrain",
                          params={"constraint": "bone_lengths", "only_filled": only_filled,
                                  "targets": targets, "n_moved": moved})


def constrain_array(
    positions: NDArray[np.float64],
    movable: NDArray[np.bool_],
    skeleton: Skeleton,
    lengths: NDArray[np.float64],
    time: NDArray[np.float64] | None = None,
    /,
    *,
    targets: str = "edges",
    stats: LengthStats | None = None,
) -> NDArray[np.float64]:
    """Array form of :func:`bone_lengths` (what :func:`skelfix.repair` and the bench run).

    ``targets="edges"`` projects onto :func:`length_targets` (with ``stats`` when given),
    ``"calibrated"`` onto ``lengths``. Returns a new array; samples not ``movable`` are
    bit-identical.
    """
    check_param("constrain_array", "targets", targets, targets in TARGETS, f"one of {TARGETS}")
    if targets == "edges":
        goal, band = length_targets(positions, movable, skeleton, lengths, time, stats=stats)
        return project_bone_lengths(positions, movable, skeleton, goal, band)
    return project_bone_lengths(positions, movable, skeleton, lengths)
