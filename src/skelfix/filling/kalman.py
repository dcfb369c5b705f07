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
from scipy.linalg.lapack import dgesv as _dgesv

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


def rts_smooth(F: NDArray[np.float64], Q: NDArray[np.float64], W: NDArray[np.float64],
               yc: NDArray[np.float64], obs: NDArray[np.bool_], m: NDArray[np.float64],
               P: NDArray[np.float64], r: float) -> NDArray[np.float64]:
    """Kalman filter + Rauch-Tung-Striebel smoother: the smoothed states ``(n, d)``.

    State ``s_t`` (``d``), transition ``s_t = F s_{t-1} + noise(Q)``, observation of the coordinates
    ``obs[t]`` of ``yc[t] = W s_t[:k] + noise(r I)`` (``k`` = ``W``'s columns; a frame with none
    observed is a pure prediction); ``m``, ``P`` the first frame's prior. Shared by ``kalman`` and
    ``lds``.

    The measurement update is :func:`_update`'s, with what does not change from frame to frame
    computed once: the Gram matrix ``Wo^T Wo`` of ``W``'s observed rows per distinct pattern of
    observed coordinates (a gap hides the same joints for many frames), ``Wo^T x_o`` of every
    frame in one product, ``r I``; the k x k system solved by LAPACK's ``dgesv`` directly. The
    same update up to rounding (filled positions within 1e-12 m of the textbook loop), at a
    fraction of the per-frame overhead that made this loop most of the cost of ``kalman``.
    """
    n, d2 = yc.shape[0], F.shape[0]
    k = W.shape[1]
    obs = np.asarray(obs, dtype=bool)
    full: NDArray[np.bool_] = np.asarray(obs.all(axis=1), dtype=bool)
    none: NDArray[np.bool_] = np.asarray(~obs.any(axis=1), dtype=bool)
    # each distinct pattern of a partly observed frame: its observed coordinates, W's rows, Gram
    kind = np.where(full, -1, -2)            # -1 every coordinate observed, -2 none, else a pattern
    part = np.flatnonzero(~full & ~none)
    pat_G: list[NDArray[np.float64]] = []
    if part.size:
        uniq, first, inv = np.unique(np.packbits(obs[part], axis=1), axis=0, return_index=True,
                                     return_inverse=True)
        kind[part] = inv.reshape(-1)
        for u in range(uniq.shape[0]):
            Wo = W[obs[part[first[u]]]]
            pat_G.append(Wo.T @ Wo)
    G_full = W.T @ W
    # Wo^T x_o of every frame at once (Wo^T (x_o - Wo m) = Wo^T x_o - G m)
    bt = np.where(obs, yc, 0.0) @ W
    rI = r * np.eye(k)
    # the mean and the covariance side by side, M = [m | P] (d x 1+d): the prediction is one
    # product for both, and so is each half of the update (G M[:k] holds G m[:k], the system
    # G P[:k, :k] and its right-hand side G P[:k, :])
    Mp, Mf = np.zeros((n, d2, 1 + d2)), np.zeros((n, d2, 1 + d2))
    M = np.concatenate([np.asarray(m, dtype=np.float64)[:, None], P], axis=1)
    FT = F.T
    Qz = np.concatenate([np.zeros((d2, 1)), Q], axis=1)
    pk = slice(1, k + 1)
    for t, kd in enumerate(kind.tolist()):
        if t > 0:
            M = F @ M
            M[:, 1:] = M[:, 1:] @ FT
            M += Qz
        Mp[t] = M
        if kd != -2:
            G = G_full if kd == -1 else pat_G[kd]
            GM = G @ M[:k]
            GM[:, 0] -= bt[t]          # minus _update's right-hand side Wo^T (x_o - Wo m)
            _, _, sol, info = _dgesv(rI + GM[:, pk], GM)
            if info > 0:
                raise np.linalg.LinAlgError("Singular matrix")
            M = M - M[:, pk] @ sol
        Mf[t] = M
    ms, mp = Mf[:, :, 0].copy(), Mp[:, :, 0]
    Ps, Pp = Mf[:, :, 1:], Mp[:, :, 1:]
    # RTS backward pass: the gains C_t = Ps_t F^T Pp_{t+1}^-1 do not depend on the smoothed
    # values, so they are solved in batches; only the means are carried back (the smoothed
    # covariances are not needed for the estimate)
    step = 2048
    for hi in range(n - 1, 0, -step):
        lo = max(0, hi - step)
        # C_t^T = Pp_{t+1}^-T (Ps_t F^T)^T, for t = lo .. hi-1
        Ct = np.linalg.solve(np.swapaxes(Pp[lo + 1:hi + 1], 1, 2), np.swapaxes(Ps[lo:hi] @ FT, 1, 2))
        for t in range(hi - 1, lo - 1, -1):
            ms[t] += (ms[t + 1] - mp[t + 1]) @ Ct[t - lo]
    return ms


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
