"""``hankel``: time-delay embedded low-rank completion of the take (missing-data M-SSA).

After Kondrashov D., Ghil M. (2006) "Spatio-temporal filling of missing points in geophysical data
sets", *Nonlinear Processes in Geophysics* 13: 151-159 (iterative multichannel singular spectrum
analysis with missing values), applied to the joints of one take as Liu & McMillan (2006,
"Estimation of missing markers in human motion capture", *The Visual Computer* 22) and
Tan, Hu & Su (2014, "Human motion capture data recovery via trajectory-based matrix completion")
apply low-rank completion to marker trajectories: a pose alone (``pca``) says how the joints move
together at one instant; stacking ``L`` frames of the pose into one row (a time-delay embedding)
makes each row a short trajectory of the whole body, so a low-rank model of the rows also says how
a joint continues what the body did before and after a gap.

For each *window* (the frames of one or more gaps that lie close together, with ``context_s``
seconds of context on each side, at least the gaps' own length):

1. **Joints.** The gapped joints and their nearest neighbours (mean distance over the frames where
   both are seen), ``max_joints`` in all (more when the gaps alone exceed it), each neighbour seen
   in at least ``min_observed_share`` of the window.
2. **Coordinates.** Body-centred (``frame="body"``: minus the per-frame mean of the joints seen in
   every frame of the window, as ``pca``), or the camera frame (``"world"``); each coordinate minus
   its mean, divided by its spread (at least ``noise_floor_m``) and weighted by
   ``exp(-d**2 / (2 * weight_scale_m**2))`` of its joint's distance ``d`` to the gap (the gapped
   joints 1; Gløersen & Federolf 2016's weights).
3. **Embedding.** The block Hankel (trajectory) matrix ``X[k] = [y_k, y_{k+s}, ..., y_{k+(L-1)s}]``
   over ``window_s`` seconds, its lags strided by ``s`` so that at most ``max_lags`` frames are
   stacked (a 120 Hz take costs what a 30 Hz one does).
4. **First estimate.** ``pca`` on the window with each gap's two edge frames hidden too, shifted
   (faded linearly across the gap) to meet the observed samples at the edges, so the fill has no
   step there; linear interpolation where ``pca`` cannot fill (``warm="linear"``: interpolation).
5. **Completion.** Alternating minimisation of ``||(I - U U^T) X(y)||^2 + lam * L *
   ||y_miss - y_first||^2`` over the rank-``r`` left basis ``U`` of the embedding (two warm-started
   subspace-iteration steps per round) and the missing entries (for a fixed ``U`` a quadratic form
   per coordinate: one linear solve per missing pattern), over-relaxed, at most ``n_iter`` rounds,
   until no missing entry moves by ``tol``.
6. **Setting.** ``(r, lam)`` over ``ranks`` x ``ridges``, or the first estimate alone, chosen per
   window by *pseudo-gaps*: an observed stretch of each gapped joint beside its gap, of its length
   (or 3/4 or 1/2 of it when that does not fit), hidden and completed with every setting; the
   lowest squared error wins.

Observed samples are never changed (the driver keeps them). A gap whose window has too few frames
for the embedding, or whose joint cannot be modelled, stays unfilled (NaN), as in ``pca``.
Deterministic (eigh, QR and solves only) and bounded (at most ``n_iter`` rounds per setting and
window).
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
from ._base import FillMethod, gaps
from .lds import _pseudo_gap
from .pca import PCA

_PCA = PCA()
#: over-relaxation of the alternating steps (1 = plain alternation; larger converges faster on
#: the long gaps, where each step moves the missing block little)
_RELAX = 1.5

__all__ = ["Hankel", "embed", "diagonal_average", "windows"]


def _is_num(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))


def embed(y: NDArray[np.float64], lags: int, stride: int, /) -> NDArray[np.float64]:
    """The block Hankel matrix ``(n - (lags-1)*stride, lags*d)`` of the series ``y`` ``(n, d)``."""
    n, d = y.shape
    k = n - (lags - 1) * stride
    x = np.empty((k, lags * d))
    for lag in range(lags):
        x[:, lag * d:(lag + 1) * d] = y[lag * stride:lag * stride + k]
    return x


def diagonal_average(x: NDArray[np.float64], n: int, lags: int, stride: int, /) -> NDArray[np.float64]:
    """The series ``(n, d)`` whose :func:`embed` is nearest ``x``: each frame the mean of its copies."""
    k, ld = x.shape
    d = ld // lags
    y = np.zeros((n, d))
    cnt = np.zeros(n)
    for lag in range(lags):
        y[lag * stride:lag * stride + k] += x[:, lag * d:(lag + 1) * d]
        cnt[lag * stride:lag * stride + k] += 1.0
    out: NDArray[np.float64] = y / np.maximum(cnt, 1.0)[:, None]
    return out


def windows(rows: NDArray[np.bool_], ctx: int, /) -> list[tuple[int, int]]:
    """Windows ``(lo, hi)``: each run of gap rows with ``max(ctx, its length)`` frames each side,
    windows that overlap merged."""
    n = rows.size
    out: list[tuple[int, int]] = []
    for a, b in runs(rows):
        c = max(ctx, b - a)
        lo, hi = max(0, a - c), min(n, b + c)
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], hi))
        else:
            out.append((lo, hi))
    return out


def _interp_columns(y: NDArray[np.float64], obs: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Linear interpolation in time of every column over its unobserved rows (held at the ends)."""
    out = np.where(obs, y, 0.0)
    t = np.arange(y.shape[0], dtype=np.float64)
    for c in np.flatnonzero(~obs.all(axis=0)):
        o = obs[:, c]
        if o.any():
            out[~o, c] = np.interp(t[~o], t[o], y[o, c])
    return out


@register
@dataclass(frozen=True, kw_only=True)
class Hankel(FillMethod):
    """Time-delay embedded low-rank completion (missing-data M-SSA) on windows around the gaps.

    Parameters
    ----------
    window_s
        Length of the time-delay embedding (seconds): how much of a trajectory one row holds.
    max_lags
        Most frames stacked in one row (the lags are strided to fit ``window_s``).
    context_s
        Seconds of context on each side of the gaps (at least the gap's own length is used).
    max_joints
        Joints modelled per window: the gapped ones and their nearest neighbours.
    ranks
        Candidate ranks of the embedding (capped by ``max_rank`` and the window's size).
    max_rank
        Upper bound on the rank.
    weight_scale_m
        ``sigma`` of the neighbours' distance weights, metres.
    noise_floor_m
        Floor of the spread each coordinate is divided by, metres.
    n_iter
        Most alternation rounds per completion.
    tol
        Stop when no missing entry moves by more than this (in the standardised coordinates).
    ridges
        Candidate pulls ``lam`` of the completion toward the first estimate.
    warm
        The first estimate: ``"pca"`` (edge-matched) or ``"linear"`` interpolation.
    frame
        ``"body"`` (minus the mean of the joints seen throughout the window) or ``"world"``.
    min_observed_share
        Neighbours seen in fewer than this share of the window's frames are not modelled.

    Notes
    -----
    See the module docstring for the method and its sources.
    """

    name = "hankel"
    summary = ("time-delay embedded low-rank completion of the joints around each gap "
               "(missing-data M-SSA, Kondrashov & Ghil 2006)")
    window_s: float = 0.5
    max_lags: int = 16
    context_s: float = 4.0
    max_joints: int = 12
    ranks: tuple[int, ...] = (4, 8, 16)
    max_rank: int = 40
    weight_scale_m: float = 0.3
    noise_floor_m: float = 0.005
    n_iter: int = 60
    tol: float = 1e-4
    ridges: tuple[float, ...] = (0.001, 0.1)
    warm: Literal["pca", "linear"] = "pca"
    frame: Literal["body", "world"] = "body"
    min_observed_share: float = 0.5

    def validate(self) -> None:
        for k in ("window_s", "context_s", "tol"):
            v = getattr(self, k)
            check_param("hankel", k, v, _is_num(v) and 0 < v <= 3600, "a float in (0, 3600]")
        check_param("hankel", "ridges", self.ridges,
                    isinstance(self.ridges, tuple) and len(self.ridges) > 0
                    and all(_is_num(v) and 0 < v <= 1e6 for v in self.ridges),
                    "a non-empty tuple of floats in (0, 1e6]")
        check_param("hankel", "warm", self.warm, self.warm in ("pca", "linear"), "'pca' or 'linear'")
        check_param("hankel", "ranks", self.ranks,
                    isinstance(self.ranks, tuple) and len(self.ranks) > 0
                    and all(isinstance(r, int) and not isinstance(r, bool) and r >= 1 for r in self.ranks),
                    "a non-empty tuple of ints >= 1")
        for k in ("weight_scale_m", "noise_floor_m"):
            v = getattr(self, k)
            check_param("hankel", k, v, _is_num(v) and 0 < v <= 100, "a float in (0, 100]")
        for k in ("min_observed_share",):
            v = getattr(self, k)
            check_param("hankel", k, v, _is_num(v) and 0 < v <= 1, "a float in (0, 1]")
        for k, lo in (("max_lags", 1), ("max_joints", 1), ("max_rank", 1), ("n_iter", 1)):
            v = getattr(self, k)
            check_param("hankel", k, v, isinstance(v, int) and not isinstance(v, bool) and lo <= v <= 10**4,
                        f"an int in {lo}..10000")
        check_param("hankel", "frame", self.frame, self.frame in ("body", "world"), "'body' or 'world'")

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        n = positions.shape[0]
        out = positions
        if n < 4 or not fillable.any():
            return out
        dt = float(np.median(np.diff(time)))
        if not (np.isfinite(dt) and dt > 0):
            return out
        ctx = max(1, int(round(self.context_s / dt)))
        est = np.full_like(positions, np.nan)
        for lo, hi in windows(np.asarray(fillable.any(axis=1), dtype=bool), ctx):
            w_fill = fillable[lo:hi]
            try:
                rec, cols = self._window(positions[lo:hi], w_fill, dt, skeleton)
            except np.linalg.LinAlgError:      # a degenerate window: its gaps stay missing
                continue
            if rec is not None:
                est[lo:hi, cols] = rec
        for g in gaps(fillable):
            out[g.start:g.stop, g.joint] = est[g.start:g.stop, g.joint]
        return out

    def _window(self, pos: NDArray[np.float64], fill_w: NDArray[np.bool_], dt: float,
                skeleton: Skeleton) -> tuple[NDArray[np.float64] | None, NDArray[np.intp]]:
        """The reconstruction ``(n_w, len(cols), 3)`` of the modelled joints ``cols`` of one window."""
        nw, nj = pos.shape[:2]
        known = ~np.isnan(pos[..., 0])
        gapped = np.flatnonzero(fill_w.any(axis=0))
        empty = np.zeros(0, dtype=np.intp)
        lags_want = max(2, int(round(self.window_s / dt)) + 1)
        stride = max(1, -(-(lags_want - 1) // max(self.max_lags - 1, 1)))
        lags = min(self.max_lags, (lags_want - 1) // stride + 1)
        # the embedding needs rows: at least as many as the lags, and every frame covered
        while lags > 1 and nw - (lags - 1) * stride < max(lags, stride, 8):
            lags -= 1
        if nw - (lags - 1) * stride < max(stride, 4):
            return None, empty
        share = known.mean(axis=0)
        complete = known.all(axis=0)
        if self.frame == "body" and complete.any():
            ref = pos[:, complete].mean(axis=1)
        else:
            ref = np.zeros((nw, 3))
        rel = pos - ref[:, None]
        # nearest neighbours of the gapped joints, by mean distance where both are seen
        others = np.flatnonzero((share >= self.min_observed_share) & ~fill_w.any(axis=0))
        near = np.zeros(0)
        if others.size:
            d = np.linalg.norm(rel[:, gapped][:, :, None] - rel[:, others][:, None], axis=3)
            ok = np.isfinite(d)
            md = np.where(ok, d, 0.0).sum(axis=0) / np.maximum(ok.sum(axis=0), 1)
            md = np.where(ok.any(axis=0), md, np.inf).min(axis=0)
            n_more = max(self.max_joints - gapped.size, min(4, others.size))
            order = np.argsort(md, kind="stable")[:n_more]
            others, near = others[order], md[order]
        cols = np.concatenate([gapped, others]).astype(np.intp)
        # per joint weight: the gapped joints 1, a neighbour exp(-d^2 / (2 sigma^2)) of its distance
        wj = np.concatenate([np.ones(gapped.size),
                             np.exp(-np.nan_to_num(near, posinf=1e3) ** 2 / (2 * self.weight_scale_m**2))])
        wc = np.repeat(np.maximum(wj, 1e-3), 3)
        y = rel[:, cols].reshape(nw, -1)
        obs = np.isfinite(y)
        if not obs.any(axis=0).all():
            return None, empty
        cnt = np.maximum(obs.sum(axis=0), 1)
        mu = np.where(obs, y, 0.0).sum(axis=0) / cnt
        sd = np.sqrt((np.where(obs, y - mu, 0.0) ** 2).sum(axis=0) / cnt)
        scale = wc / np.maximum(sd, self.noise_floor_m)
        y = np.where(obs, (y - mu) * scale, 0.0)
        miss = ~obs
        r_max = max(1, min(self.max_rank, min(nw - (lags - 1) * stride, lags * y.shape[1]) - 1))
        ranks = sorted({min(r, r_max) for r in self.ranks})
        settings: list[tuple[int, float] | None] = [(r, lam) for r in ranks for lam in self.ridges]
        if self.warm == "pca":
            settings.append(None)            # the warm start alone (pca)

        def first(hidden: NDArray[np.bool_]) -> NDArray[np.float64]:
            """The first estimate of ``y`` with the joint samples ``hidden`` missing too."""
            m = miss | np.repeat(hidden[:, cols], 3, axis=1)
            est = _interp_columns(y, ~m)
            if self.warm == "pca":
                # pca with each gap's two edge frames hidden too, so that its estimate can be
                # shifted (faded linearly across the gap) to meet the observed samples there
                want = (fill_w | hidden) & np.isnan(pos[..., 0]) | hidden
                edge = np.zeros_like(want)
                spans = [(jc, a, b) for jc in gapped for a, b in runs(want[:, jc])
                         if a >= 1 and b < nw and known[a - 1, jc] and known[b, jc]]
                for jc, a, b in spans:
                    edge[[a - 1, b], jc] = True
                p = np.array(pos, copy=True)
                p[want | edge] = np.nan
                got = _PCA.fill_array(p, np.arange(nw, dtype=np.float64) * dt, fillable=want | edge, skeleton=skeleton)
                for jc, a, b in spans:
                    e0, e1 = got[a - 1, jc] - pos[a - 1, jc], got[b, jc] - pos[b, jc]
                    if np.isfinite(e0).all() and np.isfinite(e1).all():
                        u = (np.arange(a, b) - (a - 1))[:, None] / (b - a + 1)
                        got[a:b, jc] -= (1 - u) * e0 + u * e1
                g = ((got - ref[:, None])[:, cols].reshape(nw, -1) - mu) * scale
                ok = np.repeat(want[:, cols], 3, axis=1) & np.isfinite(g)
                est = np.where(ok, g, est)
            return est

        def run(y0: NDArray[np.float64], m: NDArray[np.bool_], st: tuple[int, float] | None
                ) -> NDArray[np.float64]:
            if st is None:
                return y0
            return _complete(y0, m, lags, stride, st[0], self.n_iter, self.tol, st[1])

        best: tuple[int, float] | None = settings[0]
        if len(settings) > 1:
            # the setting by pseudo-gaps: observed stretches of the gapped joints beside their
            # gaps, of the gaps' length, hidden and completed with every setting
            hid = np.zeros((nw, nj), dtype=bool)
            for jcol in gapped:
                o_j = known[:, jcol] & ~fill_w[:, jcol]
                for a, b in runs(fill_w[:, jcol]):
                    for pa, pb in _pseudo_gap(o_j, a, b):
                        hid[pa:pb, jcol] = True
            if hid.any():
                h = np.repeat(hid[:, cols], 3, axis=1)
                y0 = first(hid)
                errs = [float((((run(y0, miss | h, st) - y) / scale)[h] ** 2).mean()) for st in settings]
                best = settings[int(np.argmin(errs))]
        z = run(first(np.zeros((nw, nj), dtype=bool)), miss, best)
        rec = (z / scale + mu).reshape(nw, cols.size, 3) + ref[:, None]
        return rec, cols


def _complete(y0: NDArray[np.float64], miss: NDArray[np.bool_], lags: int, stride: int, rank: int,
              n_iter: int, tol: float, ridge: float) -> NDArray[np.float64]:
    """``y0`` ``(n, d)`` (its ``miss`` entries holding a first estimate) with those entries completed
    so that its embedding is near rank ``rank``, each pulled toward its first estimate with weight
    ``ridge``: alternately the embedding's leading left singular vectors and the missing entries
    that fit them best (:func:`_impute`)."""
    y = y0
    if not miss.any():
        return y
    U = _left_basis(embed(y, lags, stride), rank)
    pats = _patterns(miss)
    for _ in range(n_iter):
        new = _impute(y, pats, U, lags, stride, ridge, y0)
        step = float(np.abs(new[miss] - y[miss]).max())
        y = y + _RELAX * (new - y)
        if step < tol:
            break
        x = embed(y, lags, stride)
        for _ in range(2):     # subspace iteration, warm-started from the last basis
            U = np.linalg.qr(x @ (x.T @ U))[0]
    return y


def _left_basis(x: NDArray[np.float64], r: int, /) -> NDArray[np.float64]:
    """The ``r`` leading left singular vectors of ``x``, from the Gram matrix of its smaller side."""
    k, c = x.shape
    if k <= c:
        vec = np.linalg.eigh(x @ x.T)[1][:, ::-1]
        return np.ascontiguousarray(vec[:, :r])
    ev, vec = np.linalg.eigh(x.T @ x)
    ev, vec = np.maximum(ev[::-1], 0.0), vec[:, ::-1]
    u = (x @ vec[:, :r]) / np.sqrt(np.maximum(ev[:r], 1e-300))
    return np.asarray(np.linalg.qr(u)[0])


def _patterns(miss: NDArray[np.bool_], /) -> list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]]:
    """The columns of ``miss`` that share a missing pattern: ``(columns, missing rows, observed rows)``."""
    pats, which = np.unique(miss.T, axis=0, return_inverse=True)
    which = which.reshape(-1)
    return [(np.flatnonzero(which == i), np.flatnonzero(pat), np.flatnonzero(~pat))
            for i, pat in enumerate(pats) if pat.any()]


def _impute(y: NDArray[np.float64], pats: list[tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]],
            U: NDArray[np.float64], lags: int, stride: int, ridge: float,
            anchor: NDArray[np.float64]) -> NDArray[np.float64]:
    """The missing entries of ``y`` ``(n, d)`` (``pats``: :func:`_patterns`) that make every lagged
    copy of each column lie nearest the span of ``U`` (the embedding's rank-r column space), pulled
    toward ``anchor`` with weight ``ridge`` per lag.

    The residual ``||(I - U U^T) embed(y)||^2`` is, column by column, the quadratic form
    ``y_c^T A y_c`` with ``A = sum_lag S^T (I - U U^T) S`` (``S`` picks the lag's rows), so with
    ``U`` fixed the missing entries of each column are one linear solve.
    """
    n = y.shape[0]
    k = U.shape[0]
    rows = np.unique(np.concatenate([m for _, m, _ in pats]))   # only A's rows of missing frames
    where = np.full(n, -1, dtype=np.intp)
    where[rows] = np.arange(rows.size)
    A = np.zeros((rows.size, n))
    for lag in range(lags):
        s0 = lag * stride
        r = rows - s0
        v = (r >= 0) & (r < k)
        A[np.flatnonzero(v), s0:s0 + k] -= U[r[v]] @ U.T
        A[np.flatnonzero(v), rows[v]] += 1.0
    lam = ridge * lags
    out = y.copy()
    for cs, m, o in pats:
        Am = A[where[m]]
        Amm = Am[:, m]
        Amm[np.diag_indices(m.size)] += lam
        rhs = -Am[:, o] @ y[np.ix_(o, cs)] + lam * anchor[np.ix_(m, cs)]
        out[np.ix_(m, cs)] = np.linalg.solve(Amm, rhs)
    return out
