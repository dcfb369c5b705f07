"""``lds``: a linear dynamical system learned from the take, in the frame that suits each gap.

After Li L., McCann J., Pollard N., Faloutsos C. (2009) "DynaMMo: mining and summarization of
coevolving sequences with missing values", *KDD '09*: the pose is the output of a linear
dynamical system whose observation matrix (a low-dimensional pose space) and transition are
learned from the take itself, the missing coordinates being latent, and the gaps are filled by
Kalman filtering and Rauch-Tung-Striebel smoothing with the learned model. Here the learning is
split into its parts, each fitted on the window it is given:

1. **Frame.** The joints are modelled either in the camera frame (``"world"``) or in the frame of
   the gap's neighbours (``"donors"``): per frame, the weighted rigid motion (Kabsch, two rounds
   of generalised Procrustes) of the joints seen in every frame onto their mean shape, each joint
   weighted by ``exp(-d**2 / (2 * weight_scale_m**2))`` of its mean distance ``d`` to the gapped
   joints (Gløersen & Federolf 2016's weights). What moves rigidly with the neighbours is constant
   in that frame, so the linear model below captures a rigid-body fill's information too; on noisy
   trackers the frame's own jitter can cost more than it gains. ``"auto"`` (default) decides per
   gap from one *pseudo-gap* per gapped joint (observed data beside the gap, of its length, or 3/4
   or 1/2 of it when that does not fit, as the ``average`` fill does; the placement of
   :func:`skelfix.filling.auto.pseudo_spans`): both frames are fitted with it hidden and the gap
   takes their estimates weighted by 1 / error^2 there (a frame with a tenth of the other's weight
   is dropped and not refitted).
2. **Pose space.** Principal components of the frames in which every modelled joint is seen (as
   many as keep ``variance_share`` of the variance, at most ``max_components``); each incomplete
   frame's scores are fitted to its *observed* coordinates only. With ``em_iter > 1`` the basis is
   refined by EM-PCA with missing values (Roweis 1998; it did worse on the benchmark pilot, so one
   pass is the default).
3. **Dynamics by regularised least squares** on the scores: a second-order model, acceleration
   ``a_t = B_z z_t + B_v v_t + w_t`` with velocity ``v_t = z_t - z_{t-1}``, fitted by ridge
   regression toward ``B = 0`` (the constant-velocity model of ``kalman``, which it becomes when
   the data say nothing), so the learned transition adds what the take shows: the spring (the
   pose returning to its mean) and damping of the motion. ``w_t``'s variance is that of the
   residuals. A transition that is not stable (spectral radius above 1) is halved toward constant
   velocity until it is.
4. **Kalman filter + RTS smoother** with the learned model, each frame updated with the
   coordinates observed in it; the filled samples are the reconstruction from the smoothed scores,
   shifted linearly across each gap to meet the observed samples at both edges
   (``edge_correction``, as in ``kalman``).

Joints whose gaps overlap in time are modelled together (one fit per such group). Deterministic
(SVD and solves only), bounded (no open-ended iteration), linear in the number of frames.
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
from .auto import MARGIN
from .kalman import rts_smooth

__all__ = ["LDS"]


def _interp_columns(y: NDArray[np.float64], obs: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Linear interpolation in time of every column over its unobserved rows (held at the ends)."""
    out = y.copy()
    t = np.arange(y.shape[0], dtype=np.float64)
    for c in np.flatnonzero(~obs.all(axis=0)):
        o = obs[:, c]
        out[~o, c] = np.interp(t[~o], t[o], y[o, c])
    return out


def _edge_fit(est: NDArray[np.float64], src: NDArray[np.float64], time: NDArray[np.float64],
              a: int, b: int) -> NDArray[np.float64]:
    """``est[a:b]`` shifted, linearly in time, to meet ``src`` at frames ``a - 1`` and ``b``."""
    o0 = src[a - 1] - est[a - 1]
    o1 = src[b] - est[b]
    w = ((time[a:b] - time[a - 1]) / (time[b] - time[a - 1]))[:, None]
    out: NDArray[np.float64] = est[a:b] + (1 - w) * o0 + w * o1
    return out


def _pseudo_gap(observed: NDArray[np.bool_], a: int, b: int) -> list[tuple[int, int]]:
    """One pseudo-gap ``[(start, stop)]`` beside the gap ``a:b`` of one joint, or ``[]``.

    As :func:`skelfix.filling.auto.pseudo_spans` (``MARGIN`` frames away, the span and its two edge
    frames observed), before the gap first, then after it; when no span of the gap's length fits
    (a long gap in a short window), 3/4 and then 1/2 of it.
    """
    n = observed.shape[0]
    m = b - a
    for L in dict.fromkeys((m, max(3, (3 * m) // 4), max(3, m // 2))):
        for pa in (a - MARGIN - L, b + MARGIN):
            pb = pa + L
            if pa - 1 >= 0 and pb + 1 <= n and observed[pa - 1:pb + 1].all():
                return [(pa, pb)]
    return []


def _gap_groups(fillable: NDArray[np.bool_]) -> list[NDArray[np.intp]]:
    """The joints with gaps, grouped so that joints whose gaps overlap in time share a group."""
    js = [int(j) for j in np.flatnonzero(fillable.any(axis=0))]
    parent = {j: j for j in js}

    def root(j: int) -> int:
        while parent[j] != j:
            parent[j] = parent[parent[j]]
            j = parent[j]
        return j

    for a_i, a in enumerate(js):
        for b in js[a_i + 1:]:
            if (fillable[:, a] & fillable[:, b]).any():
                parent[root(b)] = root(a)
    groups: dict[int, list[int]] = {}
    for j in js:
        groups.setdefault(root(j), []).append(j)
    return [np.array(g, dtype=np.intp) for g in groups.values()]


def _scores(y: NDArray[np.float64], obs: NDArray[np.bool_], m: NDArray[np.float64],
            W: NDArray[np.float64], rows: NDArray[np.intp], lam: float) -> NDArray[np.float64]:
    """Scores of every frame: projection for complete frames, ridge fit to the observed part otherwise."""
    z = (y - m) @ W
    if rows.size == 0:
        return z
    k = W.shape[1]
    patterns, which = np.unique(obs[rows], axis=0, return_inverse=True)
    for i, o in enumerate(patterns):           # frames that miss the same coordinates: one solve
        ts = rows[which.ravel() == i]
        Wo = W[o]
        rhs = Wo.T @ (y[np.ix_(ts, np.flatnonzero(o))] - m[o]).T
        z[ts] = np.linalg.solve(Wo.T @ Wo + lam * np.eye(k), rhs).T
    return z


@register
@dataclass(frozen=True, kw_only=True)
class LDS(FillMethod):
    """Learned pose space and second-order dynamics, Kalman/RTS, in the world or the neighbours' frame.

    Parameters
    ----------
    variance_share
        Share of the pose variance the components keep.
    max_components
        Upper bound on the number of components.
    em_iter
        EM-PCA passes over the pose space (1: the complete frames' components only).
    dynamics
        ``"learned"`` (the fitted transition) or ``"constant_velocity"`` (``kalman``'s model).
    ridge
        Pull of the learned transition toward constant velocity, as a share of the regressors'
        mean energy.
    noise_floor_m
        Floor of the spread each coordinate is scaled by when ``standardise`` (metres).
    weight_scale_m
        ``sigma`` of the nearness weights of the donors' frame (and of ``distance_weights``), metres.
    standardise
        Scale every coordinate to unit variance before the pose space (off: it did worse).
    frame
        ``"auto"`` (per gap, by a pseudo-gap), ``"world"`` or ``"donors"`` (see the module notes).
    distance_weights
        Also weight the coordinates of the pose space by nearness to the gap (off: it did worse).
    edge_correction
        Shift each filled gap to meet the observed samples at its edges.
    min_observed_share
        Joints seen in fewer than this share of the frames are left out of the model (their gaps
        stay unfilled).

    Notes
    -----
    See the module docstring for the method and its sources.
    """

    name = "lds"
    summary = ("linear dynamical system learned from the take (pose space, fitted dynamics, RTS; DynaMMo), "
               "in the world or the gap neighbours' rigid frame")
    variance_share: float = 0.99
    max_components: int = 16
    em_iter: int = 1
    dynamics: Literal["learned", "constant_velocity"] = "learned"
    ridge: float = 0.01
    noise_floor_m: float = 0.005
    weight_scale_m: float = 0.2
    standardise: bool = False
    frame: Literal["auto", "world", "donors"] = "auto"
    distance_weights: bool = False
    edge_correction: bool = True
    min_observed_share: float = 0.5

    def validate(self) -> None:
        for k in ("ridge", "noise_floor_m"):
            v = getattr(self, k)
            check_param("lds", k, v, isinstance(v, (int, float)) and not isinstance(v, bool)
                        and bool(np.isfinite(v)) and v > 0, "a float > 0")
        check_param("lds", "weight_scale_m", self.weight_scale_m,
                    isinstance(self.weight_scale_m, (int, float)) and not isinstance(self.weight_scale_m, bool)
                    and bool(np.isfinite(self.weight_scale_m)) and 0 < self.weight_scale_m <= 100,
                    "a float in (0, 100]")
        for k in ("variance_share", "min_observed_share"):
            v = getattr(self, k)
            check_param("lds", k, v, isinstance(v, (int, float)) and not isinstance(v, bool)
                        and 0 < v <= 1, "a float in (0, 1]")
        for k in ("max_components", "em_iter"):
            v = getattr(self, k)
            check_param("lds", k, v, isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 1000,
                        "an int in 1..1000")
        check_param("lds", "dynamics", self.dynamics, self.dynamics in ("learned", "constant_velocity"),
                    "'learned' or 'constant_velocity'")
        check_param("lds", "frame", self.frame, self.frame in ("auto", "world", "donors"),
                    "'auto', 'world' or 'donors'")
        for k in ("edge_correction", "standardise", "distance_weights"):
            check_param("lds", k, getattr(self, k), isinstance(getattr(self, k), bool), "True or False")

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        n, nj = positions.shape[:2]
        out = positions
        if n < 8:
            return out
        known = ~np.isnan(positions[..., 0])
        use = known.mean(axis=0) >= self.min_observed_share
        if use.sum() < 2 or not fillable[:, use].any():
            return out
        cols = np.flatnonzero(use)
        pc = positions[:, cols]
        # mean distance between the modelled joints over the frames where both are known
        diff = np.linalg.norm(pc[:, :, None] - pc[:, None, :], axis=3)
        ok = np.isfinite(diff)
        dist = np.where(ok, diff, 0.0).sum(axis=0) / np.maximum(ok.sum(axis=0), 1)
        dist[ok.sum(axis=0) == 0] = np.inf
        fill_c = fillable[:, cols]
        est = np.full_like(positions, np.nan)
        for group in _gap_groups(fill_c):
            try:
                est[:, cols[group]] = self._fill_group(pc, known[:, cols], fill_c, group, dist, time)
            except np.linalg.LinAlgError:  # a degenerate window: the group's gaps stay missing
                continue
        src = np.array(positions, copy=True)
        for g in gaps(fillable):
            if not use[g.joint]:
                continue
            if self.edge_correction:
                out[g.start:g.stop, g.joint] = _edge_fit(est[:, g.joint], src[:, g.joint], time,
                                                         g.start, g.stop)
            else:
                out[g.start:g.stop, g.joint] = est[g.start:g.stop, g.joint]
        return out

    def _fill_group(self, pc: NDArray[np.float64], known: NDArray[np.bool_], fill_c: NDArray[np.bool_],
                    group: NDArray[np.intp], dist: NDArray[np.float64], time: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
        """The estimate ``(n, len(group), 3)`` of one group of joints whose gaps overlap."""
        n, nc = pc.shape[:2]
        near = np.exp(-dist[group].min(axis=0) ** 2 / (2 * self.weight_scale_m**2))
        if self.frame != "auto":
            return self._estimate(pc, group, near, self.frame)
        # the frame chosen per gap by pseudo-gaps beside it, hidden too: both frames fitted once
        # with them hidden, weighted by 1 / error^2 there
        obs_c = known & ~fill_c
        gl: list[tuple[int, int, int]] = []
        spans: list[list[tuple[int, int]]] = []
        for j in group:
            for a, b in runs(fill_c[:, j]):
                gl.append((int(j), a, b))
                spans.append(_pseudo_gap(obs_c[:, j], a, b))
        pmask = np.zeros_like(fill_c)
        for (j, _, _), sp in zip(gl, spans, strict=True):
            for pa, pb in sp:
                pmask[pa:pb, j] = True
        if not pmask.any():
            return self._estimate(pc, group, near, "world")
        hidden = np.array(pc, copy=True)
        hidden[pmask] = np.nan
        errs = []
        for frame in ("world", "donors"):
            full = np.full((n, nc, 3), np.nan)
            full[:, group] = self._estimate(hidden, group, near, frame)
            e = []
            for (j, _, _), sp in zip(gl, spans, strict=True):
                for pa, pb in sp:
                    seg = _edge_fit(full[:, j], pc[:, j], time, pa, pb)
                    e.append(np.linalg.norm(seg - pc[pa:pb, j], axis=1).mean())
            errs.append(float(np.mean(e)) if e and np.isfinite(e).all() else np.inf)
        w = 1.0 / np.maximum(np.array(errs), 1e-9) ** 2
        if not np.isfinite(errs).any():
            w = np.array([1.0, 0.0])
        w = np.where(w >= 0.1 * w.max(), w, 0.0)      # a clear loser is not refitted
        w = w / w.sum()
        rec = np.zeros((n, group.size, 3))
        for wi, frame in zip(w, ("world", "donors"), strict=True):
            if wi > 0:
                rec += wi * self._estimate(pc, group, near, frame)
        return rec

    def _estimate(self, pc: NDArray[np.float64], group: NDArray[np.intp], near: NDArray[np.float64],
                  frame: str) -> NDArray[np.float64]:
        """The model's reconstruction ``(n, len(group), 3)`` of the joints ``group`` in ``frame``."""
        n, nc = pc.shape[:2]
        complete: NDArray[np.bool_] = np.asarray(np.isfinite(pc[..., 0]).all(axis=0))
        ref, R = self._frame(pc, complete, near, frame)
        rel = pc - ref[:, None]
        if R is not None:
            rel = np.einsum("tji,tkj->tki", R, rel)   # R.T @ v: the donors' frame
        x = rel.reshape(n, -1)
        obs = np.isfinite(x)
        cnt = np.maximum(obs.sum(axis=0), 1)
        mu = np.where(obs, x, 0.0).sum(axis=0) / cnt
        if self.standardise:
            sd = np.sqrt((np.where(obs, x - mu, 0.0) ** 2).sum(axis=0) / cnt)
            sd = np.maximum(sd, self.noise_floor_m)
        else:
            sd = np.ones_like(mu)
        if self.distance_weights:
            wj = np.maximum(near, 1e-3)
            wj[group] = 1.0
        else:
            wj = np.ones(nc)
        wc = np.repeat(wj, 3)
        ok = obs.any(axis=0)
        y = np.zeros_like(x)
        y[:, ok] = _interp_columns(np.where(obs, (x - mu) / sd, 0.0)[:, ok], obs[:, ok]) * wc[ok]
        W, m, z, r = self._pose_space(y, obs)
        zs = self._smooth(y, obs, W, m, z, r)
        rec = (((m + zs @ W.T) / wc) * sd + mu).reshape(n, nc, 3)
        if R is not None:
            rec = np.einsum("tij,tkj->tki", R, rec)
        return (rec + ref[:, None])[:, group]

    def _frame(self, pc: NDArray[np.float64], complete: NDArray[np.bool_], near: NDArray[np.float64],
               frame: str) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """Origin ``(n, 3)`` and rotation ``(n, 3, 3)`` (or None) of the frame the model works in.

        ``"donors"``: the weighted rigid motion (Kabsch) of the joints seen in every frame, weighted
        by nearness to the gap (``near``), onto their mean shape, so that what moves rigidly with the
        gap's neighbours is constant in it; ``"world"``: the camera frame.
        """
        n = pc.shape[0]
        if not complete.any() or frame == "world":
            return np.zeros((n, 3)), None
        d = pc[:, complete]
        w = near[complete] + 1e-6
        w = w / w.sum()
        c = (d * w[None, :, None]).sum(axis=1)
        q = d - c[:, None]
        R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        if complete.sum() < 3:
            return c, R
        shape = q[0]
        for _ in range(2):                    # generalised Procrustes: align, average, align again
            H = np.einsum("j,tja,jb->tab", w, q, shape)      # sum_j w q_tj shape_j^T
            U, _, Vt = np.linalg.svd(H)
            sgn = np.sign(np.linalg.det(U @ Vt))
            U[:, :, 2] *= sgn[:, None]
            R = U @ Vt                         # q_t ~ R_t @ shape
            shape = np.einsum("tba,tjb->ja", R, q) / n
        return c, R

    def _pose_space(self, y: NDArray[np.float64], obs: NDArray[np.bool_]) -> tuple[
            NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
        """EM-PCA: basis ``W`` (d, k), mean ``m``, scores ``z`` (n, k), residual variance ``r``."""
        miss = ~obs
        rows = np.flatnonzero(miss.any(axis=1))
        complete = ~miss.any(axis=1)
        # the first basis: the complete frames when there are enough of them, else the frames
        # completed by interpolation in time
        first = complete if complete.sum() >= max(20, y.shape[0] // 4) else np.ones_like(complete)
        k = 0
        W = m = z = np.zeros(0)
        lam = 1e-6
        for it in range(self.em_iter):
            yy = y[first] if it == 0 else y
            m = yy.mean(axis=0)
            _, s, vt = np.linalg.svd(yy - m, full_matrices=False)
            if k == 0:
                var = s**2
                k = int(np.searchsorted(np.cumsum(var), self.variance_share * var.sum()) + 1)
                k = max(1, min(k, self.max_components, vt.shape[0]))
                lam = 1e-6 * float(var[0]) / yy.shape[0] + 1e-9
            W = vt[:k].T
            z = _scores(y, obs, m, W, rows, lam)
            new = m + z @ W.T
            step = float(np.abs(new[miss] - y[miss]).max()) if miss.any() else 0.0
            y = np.where(miss, new, y)
            if step < 1e-3:
                break
        res = np.where(obs, y - (m + z @ W.T), 0.0)
        r = float((res**2).sum() / max(obs.sum(), 1)) + 1e-6
        return W, m, z, r

    def _transition(self, z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``F`` (2k, 2k) on the state ``[z_t, v_t]`` and the acceleration noise covariance ``Qa`` (k, k)."""
        n, k = z.shape
        v = np.diff(z, axis=0)               # v[t-1] = z[t] - z[t-1]
        acc = np.diff(v, axis=0)             # acc[t-1] = v[t] - v[t-1], t = 1..n-2 -> regress on z[t], v[t-1]
        S = np.hstack([z[1:-1], v[:-1]])     # (n-2, 2k)
        B = np.zeros((k, 2 * k))
        if self.dynamics == "learned" and n > 4 * k:
            lam = self.ridge * float((S**2).sum()) / max(S.shape[0], 1) / (2 * k) * 1.0
            B = np.linalg.solve(S.T @ S + lam * np.eye(2 * k), S.T @ acc).T
        Bz, Bv = B[:, :k], B[:, k:]
        eye = np.eye(k)
        F = np.block([[eye + Bz, eye + Bv], [Bz, eye + Bv]])
        for _ in range(20):
            if np.abs(np.linalg.eigvals(F)).max() <= 1.0 + 1e-9:
                break
            Bz, Bv = 0.5 * Bz, 0.5 * Bv
            F = np.block([[eye + Bz, eye + Bv], [Bz, eye + Bv]])
        else:
            F = np.block([[eye, eye], [np.zeros((k, k)), eye]])
            Bz = Bv = np.zeros((k, k))
        res = acc - S @ np.hstack([Bz, Bv]).T
        Qa = np.diag(np.maximum(res.var(axis=0), 1e-10))
        return F, Qa

    def _smooth(self, y: NDArray[np.float64], obs: NDArray[np.bool_], W: NDArray[np.float64],
                m: NDArray[np.float64], z: NDArray[np.float64], r: float) -> NDArray[np.float64]:
        """RTS-smoothed scores (n, k) under the learned model, from the observed coordinates only."""
        n, k = z.shape
        F, Qa = self._transition(z)
        G = np.vstack([np.eye(k), np.eye(k)])
        Q = G @ Qa @ G.T
        x0 = np.concatenate([z[0], z[1] - z[0]])
        P = np.diag(np.concatenate([z.var(axis=0), np.diff(z, axis=0).var(axis=0)]) + 1e-9)
        ms = rts_smooth(F, Q, W, y - m, obs, x0, P, r)
        return ms[:, :k]
