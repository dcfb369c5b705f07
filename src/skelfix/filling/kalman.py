"""``kalman``: a Kalman filter with Rauch-Tung-Striebel smoothing in a low-dimensional pose space.

After Burke M., Lasenby J. (2016) "Estimation and tracking of partially observed human motion
in low-dimensional space", *Pattern Recognition* 52 (and their earlier PCA-Kalman work on
missing marker estimation): the pose is the mean pose plus a few principal components learned
from the complete frames, the component scores follow a constant-velocity model, and each frame
updates the state with whatever coordinates were observed (a frame with none is a pure prediction,
as in filterpy's convention of skipping the update). The RTS smoother then runs backwards, so a
gap is estimated from both sides. The filled samples are the reconstruction from the smoothed
scores.

One addition, on by default (``edge_correction``): the reconstruction error of the few
components is a slowly varying offset per joint, so the estimate is shifted to meet the observed
samples at both edges of each gap (the offset is interpolated linearly in time, as in pattern
fill). With ``edge_correction=False`` the method is the plain published filter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..skeleton import Skeleton
from . import register
from ._base import FillMethod, gaps

__all__ = ["Kalman"]


def _update(m: NDArray[np.float64], P: NDArray[np.float64], Wo: NDArray[np.float64],
            xo: NDArray[np.float64], r: float, G: NDArray[np.float64] | None = None
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The Kalman measurement update for ``x_o = Wo @ m[:k] + noise(r I)``, in k dimensions.

    The textbook form, ``K = P H^T (H P H^T + r I)^-1`` with ``H = [Wo, 0]``, solves a system as
    large as the number of observed coordinates (up to 96 per frame). Since
    ``Wo^T (Wo Pkk Wo^T + r I)^-1 = (r I + G Pkk)^-1 Wo^T`` with ``G = Wo^T Wo`` (multiply out
    ``(r I + G Pkk) Wo^T = Wo^T (r I + Wo Pkk Wo^T)``), the same update needs only a k x k solve
    (k = the number of components, at most 12): the same result, several times faster. ``G`` may
    be passed when known (the frames where every coordinate is observed share one).
    """
    k = Wo.shape[1]
    Pk = P[:, :k]
    G = Wo.T @ Wo if G is None else G
    A = r * np.eye(k) + G @ P[:k, :k]
    y = xo - Wo @ m[:k]
    sol = np.linalg.solve(A, np.column_stack([Wo.T @ y, G @ P[:k, :]]))
    return m + Pk @ sol[:, 0], P - Pk @ sol[:, 1:]


def _linear_recursion(A: NDArray[np.float64], c: NDArray[np.float64], x0: NDArray[np.float64],
                      chunk: int) -> NDArray[np.float64]:
    """``x_t = A_t x_{t-1} + c_t`` for ``t = 0 .. n-1`` from ``x_{-1} = x0``: the states ``(n, d)``.

    Exact linear algebra in chunks of ``chunk`` frames run side by side: each chunk from a zero
    state, carrying the product of its ``A_t`` along (only its last value is kept), then the
    chunks' true starting states one after another (``x_end = y_end + (A_end ... A_s) x_{s-1}``),
    then every chunk again from its true start. The per-frame Python loop is as long as one
    chunk, not the take.
    """
    n, d = c.shape
    nb = max(1, -(-n // chunk))
    ln = -(-n // nb)
    pad = nb * ln - n
    if pad:
        A = np.concatenate([A, np.broadcast_to(np.eye(d), (pad, d, d))])
        c = np.concatenate([c, np.zeros((pad, d))])
    Ab, cb = A.reshape(nb, ln, d, d), c.reshape(nb, ln, d, 1)
    y = np.zeros((nb, d, 1))
    pr = np.broadcast_to(np.eye(d), (nb, d, d))
    for i in range(ln):
        a = Ab[:, i]
        y = a @ y + cb[:, i]
        pr = a @ pr
    starts = np.empty((nb, d, 1))
    s0 = np.asarray(x0, dtype=np.float64)[:, None]
    for b in range(nb):
        starts[b] = s0
        s0 = y[b] + pr[b] @ s0
    out = np.empty((nb, ln, d, 1))
    x = starts
    for i in range(ln):
        x = Ab[:, i] @ x + cb[:, i]
        out[:, i] = x
    return out.reshape(nb * ln, d)[:n]


def _riccati(F: NDArray[np.float64], Q: NDArray[np.float64], Gf: NDArray[np.float64],
             P: NDArray[np.float64], rI: NDArray[np.float64], steps: int
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The covariance recursion of :func:`rts_smooth` for a batch of independent runs.

    ``P`` ``(b, d, d)`` the filtered covariances before the first step, ``Gf`` ``(b, steps, k, k)``
    each step's Gram matrix of the observed rows of ``W`` (zero where nothing is observed: the
    update then changes nothing). Returns the predicted covariances ``Pp`` ``(b, steps, d, d)``,
    ``Y = (r I + G Pp_kk)^-1`` ``(b, steps, k, k)`` and the last filtered covariances ``(b, d, d)``
    (the filtered covariance is ``Pp - Pp[:, :k] Y G Pp[:k]``).
    """
    b, d = P.shape[0], P.shape[1]
    k = Gf.shape[-1]
    Pp, Ys = np.empty((b, steps, d, d)), np.empty((b, steps, k, k))
    FT = F.T
    for i in range(steps):
        P = F @ P @ FT + Q
        Pp[:, i] = P
        G = Gf[:, i]
        Y = np.linalg.inv(rI + G @ P[:, :k, :k])
        Ys[:, i] = Y
        P = P - P[:, :, :k] @ (Y @ (G @ P[:, :k, :]))
    return Pp, Ys, P


def rts_smooth(F: NDArray[np.float64], Q: NDArray[np.float64], W: NDArray[np.float64],
               yc: NDArray[np.float64], obs: NDArray[np.bool_], m: NDArray[np.float64],
               P: NDArray[np.float64], r: float, *, chunk: int | None = None, warmup: int = 64,
               tol: float = 1e-12) -> NDArray[np.float64]:
    """Kalman filter + Rauch-Tung-Striebel smoother: the smoothed states ``(n, d)``.

    State ``s_t`` (``d``), transition ``s_t = F s_{t-1} + noise(Q)``, observation of the coordinates
    ``obs[t]`` of ``yc[t] = W s_t[:k] + noise(r I)`` (``k`` = ``W``'s columns; a frame with none
    observed is a pure prediction); ``m``, ``P`` the first frame's prior. Shared by ``kalman`` and
    ``lds``.

    The textbook filter and RTS smoother (``tests/test_fill_fast_paths.py`` keeps that plain loop),
    computed with a per-frame Python loop about ``chunk + warmup`` frames long instead of the
    take's length (``chunk`` by default about ``sqrt(n warmup / 17)`` frames for the covariances and
    ``sqrt(n / 2)`` for the means: where a batched step's fixed cost balances its per-chunk cost):

    - the measurement update is :func:`_update`'s k x k form, the Gram matrix ``Wo^T Wo`` once per
      distinct pattern of observed coordinates, ``Wo^T x_o`` of every frame in one product.
    - the covariances do not depend on the data, and the filter forgets its starting covariance
      within a few dozen observed frames. The take is cut into chunks run side by side
      (batched), each started ``warmup`` frames early from the first frame's covariance, and each
      *checked*: its predicted covariance on the last frame of its warm-up must equal the previous
      chunk's (exact) one on that frame to ``tol`` relative; a chunk that fails (a long stretch
      with little observed) is run again from the exact covariance.
    - given the covariances, the filtered means are the linear recursion ``m_t = A_t m_{t-1} +
      c_t`` and the smoothed means follow from the same gains backwards (the RTS means in the
      Bryson-Frazier form, ``ms_t = mp_t - Pp_t l_t``, ``l_t = A_{t+1}^T l_{t+1} - u_t``: no
      inverse of ``Pp``), both solved exactly in chunks (:func:`_linear_recursion`).

    The same filter up to rounding (filled positions within 1e-12 m of the plain loop on the
    tests' problems and on real takes).
    """
    n, d2 = yc.shape[0], F.shape[0]
    k = W.shape[1]
    obs = np.asarray(obs, dtype=bool)
    P = np.asarray(P, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    # the Gram matrix of W's observed rows per distinct observation pattern, for every frame
    # (frames in runs of one pattern; the runs' patterns looked up in a dict: np.unique over the
    # rows would sort the whole take)
    pb = np.packbits(obs, axis=1)
    chg = np.ones(n, dtype=bool)
    chg[1:] = (pb[1:] != pb[:-1]).any(axis=1)
    starts = np.flatnonzero(chg)
    ids: dict[bytes, int] = {}
    first: list[int] = []
    run_id = np.empty(starts.size, dtype=np.int64)
    for i, s0 in enumerate(starts.tolist()):
        key = pb[s0].tobytes()
        u = ids.get(key)
        if u is None:
            u = ids[key] = len(first)
            first.append(s0)
        run_id[i] = u
    Gs = np.empty((len(first), k, k))
    for u, s0 in enumerate(first):
        Wo = W[obs[s0]]
        Gs[u] = Wo.T @ Wo
    lens = np.diff(np.append(starts, n)).astype(np.int64)
    Gf = Gs[np.repeat(run_id, lens)]   # zero where nothing is observed
    bt = np.where(obs, yc, 0.0) @ W                # Wo^T x_o of every frame
    rI = r * np.eye(k)
    Pp = np.empty((n, d2, d2))
    Y = np.empty((n, k, k))
    # frame 0: the prior, no prediction
    Pp[0] = P
    Y[0] = np.linalg.inv(rI + Gf[0] @ P[:k, :k])
    Pf0 = P - P[:, :k] @ (Y[0] @ (Gf[0] @ P[:k, :]))
    rest = n - 1
    c_cov = chunk if chunk is not None else max(16, int(round(np.sqrt(n * warmup / 17))))
    c_mean = chunk if chunk is not None else max(8, int(round(np.sqrt(n / 2))))
    if rest > 0:
        nb = max(1, (rest - warmup) // c_cov) if rest > c_cov + warmup else 1
        h = warmup if nb > 1 else 0
        ln = -(-(rest - h) // nb)
        steps = ln + h
        # chunk b runs frames 1 + b ln .. 1 + b ln + steps - 1; its first h are its warm-up
        # (chunk 0 has none: it starts from frame 0's exact covariance)
        idx = 1 + np.arange(nb)[:, None] * ln + np.arange(steps)[None, :]
        Gb = np.where((idx < n)[:, :, None, None], Gf[np.minimum(idx, n - 1)], 0.0)
        bp, by, bl = _riccati(F, Q, Gb, np.broadcast_to(Pf0, (nb, d2, d2)).copy(), rI, steps)
        own = min(steps, rest)
        Pp[1:1 + own], Y[1:1 + own] = bp[0, :own], by[0, :own]
        last = bl[0]                               # the exact filtered covariance before chunk b
        for b in range(1, nb):
            lo = 1 + b * ln + h                     # chunk b's first own frame
            if lo >= n:
                break
            hi = min(lo + ln, n)
            exact = Pp[lo - 1]
            if np.abs(bp[b, h - 1] - exact).max() > tol * np.abs(exact).max():
                # not forgotten: run this chunk again from the exact covariance
                rp, ry, rl = _riccati(F, Q, Gb[b:b + 1, h:], last[None].copy(), rI, steps - h)
                Pp[lo:hi], Y[lo:hi], last = rp[0, :hi - lo], ry[0, :hi - lo], rl[0]
            else:
                Pp[lo:hi], Y[lo:hi], last = bp[b, h:h + hi - lo], by[b, h:h + hi - lo], bl[b]
    # the filtered means: m_f = m_p - L (G m_p[:k] - b) with L = Pp[:, :k] Y, i.e.
    # m_f[t] = A_t m_f[t-1] + L_t b_t, A_t = (I - L_t [G_t 0]) F (no F at frame 0)
    L = Pp[:, :, :k] @ Y
    Ct = np.zeros((n, d2, d2))                     # I - K_t H_t = I - L_t [G_t 0]
    Ct[:, :, :k] = -(L @ Gf)
    Ct += np.eye(d2)
    A = Ct.copy()
    A[1:] = A[1:] @ F
    mf = _linear_recursion(A, (L @ bt[:, :, None])[:, :, 0], m, c_mean)
    # the smoothed means (modified Bryson-Frazier): l_t = (I - K_t H_t)^T F^T l_{t+1} - u_t,
    # u_t = [Y_t (b_t - G_t mp_t[:k]); 0] (H^T S^-1 times the innovation), l_n = 0;
    # ms_t = mp_t - Pp_t l_t
    mp = np.empty_like(mf)
    mp[0] = m
    mp[1:] = mf[:-1] @ F.T
    innov = np.zeros_like(mf)
    innov[:, :k] = (Y @ (bt - (Gf @ mp[:, :k, None])[:, :, 0])[:, :, None])[:, :, 0]
    Bt = np.swapaxes(Ct, 1, 2) @ F.T
    lam = _linear_recursion(Bt[::-1], -innov[::-1], np.zeros(d2), c_mean)[::-1]
    return mp - (Pp @ lam[:, :, None])[:, :, 0]


@register
@dataclass(frozen=True, kw_only=True)
class Kalman(FillMethod):
    """Low-dimensional (PCA) constant-velocity Kalman filter + RTS smoother over all joints.

    Parameters
    ----------
    variance_share
        Share of the pose variance the components keep (number of components chosen by it).
    max_components
        Upper bound on the number of components.
    edge_correction
        Shift each filled gap to meet the observed samples at its edges (see module notes).
    min_complete_frames
        Fewest frames with every joint known needed to learn the pose space; with fewer, the
        joints that are missing most often are left out of the model.

    Notes
    -----
    Process noise is estimated from the second differences of the component scores over the
    complete frames; observation noise from the variance the components leave unexplained.
    """

    name = "kalman"
    summary = "PCA pose space, constant-velocity Kalman filter with RTS smoothing (Burke & Lasenby 2016)"
    variance_share: float = 0.99
    max_components: int = 12
    edge_correction: bool = True
    min_complete_frames: int = 20

    def validate(self) -> None:
        check_param("kalman", "variance_share", self.variance_share,
                    isinstance(self.variance_share, (int, float)) and 0 < self.variance_share <= 1,
                    "a float in (0, 1]")
        check_param("kalman", "max_components", self.max_components,
                    isinstance(self.max_components, int) and not isinstance(self.max_components, bool)
                    and self.max_components >= 1, "an int >= 1")
        check_param("kalman", "edge_correction", self.edge_correction,
                    isinstance(self.edge_correction, bool), "True or False")
        check_param("kalman", "min_complete_frames", self.min_complete_frames,
                    isinstance(self.min_complete_frames, int) and self.min_complete_frames >= 3,
                    "an int >= 3")

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        n, nj = positions.shape[:2]
        out = positions
        known = ~np.isnan(positions[..., 0])
        # joints in the model: drop the most often missing ones until enough complete frames remain
        order = np.argsort(known.sum(axis=0))  # most missing first
        use = np.ones(nj, dtype=bool)
        for j in order:
            if known[:, use].all(axis=1).sum() >= self.min_complete_frames:
                break
            if fillable[:, j].any() and known[:, j].sum() >= self.min_complete_frames:
                # keep joints we must fill if they have enough data; drop another first
                others = [k for k in order if use[k] and not fillable[:, k].any() and k != j]
                if others:
                    use[others[0]] = False
                    continue
            use[j] = False
        cols = np.flatnonzero(use)
        complete = known[:, cols].all(axis=1)
        if complete.sum() < self.min_complete_frames or not fillable[:, cols].any():
            return out
        x = positions[:, cols].reshape(n, -1)
        mu = x[complete].mean(axis=0)
        xc = x[complete] - mu
        _, s, vt = np.linalg.svd(xc, full_matrices=False)
        var = s**2 / max(xc.shape[0] - 1, 1)
        k = int(np.searchsorted(np.cumsum(var), self.variance_share * var.sum()) + 1)
        k = max(1, min(k, self.max_components, vt.shape[0]))
        W = vt[:k].T  # (d, k)
        r = float(var[k:].sum() / max(W.shape[0], 1)) + 1e-8  # per-coordinate residual variance
        dt = float(np.median(np.diff(time))) if n > 1 else 1.0
        z = xc @ W
        tc = np.flatnonzero(complete)
        # process noise: white acceleration, variance from second differences of consecutive frames
        consec = (np.diff(tc) == 1)
        a0 = np.flatnonzero(consec[:-1] & consec[1:])
        acc = z[a0 + 2] - 2 * z[a0 + 1] + z[a0]
        q = (np.var(acc, axis=0) / dt**4) if len(acc) > 2 else var[:k] / dt**2
        q = np.maximum(q, 1e-12)
        d2 = 2 * k
        F = np.eye(d2)
        F[:k, k:] = dt * np.eye(k)
        Q = np.zeros((d2, d2))
        Q[:k, :k] = np.diag(q * dt**4 / 4)
        Q[:k, k:] = Q[k:, :k] = np.diag(q * dt**3 / 2)
        Q[k:, k:] = np.diag(q * dt**2)
        m = np.zeros(d2)
        P = np.diag(np.concatenate([var[:k], var[:k] / dt**2]))
        ms = rts_smooth(F, Q, W, x - mu, np.isfinite(x), m, P, r)
        rec = (mu + ms[:, :k] @ W.T).reshape(n, cols.size, 3)
        est = np.full_like(positions, np.nan)
        est[:, cols] = rec
        src = np.array(positions, copy=True)
        for g in gaps(fillable):
            if not use[g.joint]:
                continue
            seg = est[g.start:g.stop, g.joint]
            if self.edge_correction:
                a, b = g.start - 1, g.stop
                o0 = src[a, g.joint] - est[a, g.joint]
                o1 = src[b, g.joint] - est[b, g.joint]
                w = ((time[g.start:g.stop] - time[a]) / (time[b] - time[a]))[:, None]
                seg = seg + (1 - w) * o0 + w * o1
            out[g.start:g.stop, g.joint] = seg
        return out
