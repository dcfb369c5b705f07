"""Vector helpers, directions on the sphere and fast exact spline evaluation for the bone-based fills.

``log_map`` / ``exp_map`` compute rotation vectors exactly as :class:`scipy.spatial.transform.Rotation`
does; ``cubic_spline_at`` and ``pchip_at`` are overhead-free replicas of scipy's ``CubicSpline``
(not-a-knot) and ``PchipInterpolator`` (``tests/test_kinematics_exact.py`` checks them bit for bit).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.linalg import get_lapack_funcs
from scipy.spatial.transform import Rotation

__all__ = ["EPS", "rownorm", "normalize", "interp_nan", "log_map", "exp_map", "cubic_spline_at", "pchip_at",
           "smoothstep"]

EPS = 1e-9


def rownorm(v: NDArray[np.float64], keepdims: bool = False) -> NDArray[np.float64]:
    """``np.linalg.norm(v, axis=-1, keepdims=keepdims)`` for real ``v``: the same sum of squares
    (``sqrt(add.reduce(v * v))``), without the wrapper's overhead (it runs per gap)."""
    sq = np.add.reduce(v * v, axis=-1, keepdims=True) if keepdims else np.add.reduce(v * v, axis=-1)
    return np.asarray(np.sqrt(sq), dtype=np.float64)


def normalize(v: NDArray[np.float64]) -> NDArray[np.float64]:
    n = rownorm(v, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def interp_nan(v: NDArray[np.float64], time: NDArray[np.float64]) -> NDArray[np.float64]:
    """Fill NaN rows of ``(n, 3)`` ``v`` by linear interpolation in time (nearest at the ends)."""
    ok = np.isfinite(v).all(axis=1)
    if ok.all() or not ok.any():
        return v
    out = v.copy()
    for c in range(3):
        out[~ok, c] = np.interp(time[~ok], time[ok], v[ok, c])
    return out


def log_map(d0: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation vectors turning unit ``d0`` (3,) onto each unit row of ``d`` (m, 3), minimal angle."""
    d = np.asarray(d, dtype=np.float64)
    d0 = np.asarray(d0, dtype=np.float64)
    if d.ndim != 2 or d0.shape != (3,):
        cr = np.cross(d0, d)
        s = np.linalg.norm(cr, axis=1)
    else:  # np.cross / np.linalg.norm written out (same operations, without their overhead)
        a0, a1, a2 = d0
        b0, b1, b2 = d[:, 0], d[:, 1], d[:, 2]
        cr = np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=1)
        s = rownorm(cr)
    c = d @ d0
    ang = np.arctan2(s, c)
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = cr / s[:, None]
    axis[s < 1e-12] = 0.0
    return axis * ang[:, None]


def exp_map(d0: NDArray[np.float64], rotvec: NDArray[np.float64]) -> NDArray[np.float64]:
    """``d0`` (3,) turned by each rotation vector (m, 3).

    The same arithmetic as ``Rotation.from_rotvec(rotvec).apply(d0)`` (rotation vector ->
    quaternion -> matrix -> product) without the object set-up; a single rotation, or unusual
    shapes, go to :class:`~scipy.spatial.transform.Rotation` itself.
    """
    rv = np.asarray(rotvec, dtype=np.float64)
    d0 = np.asarray(d0, dtype=np.float64)
    if rv.ndim != 2 or rv.shape[0] < 2 or rv.shape[1] != 3 or d0.shape != (3,):
        return np.asarray(Rotation.from_rotvec(rv).apply(d0), dtype=np.float64)
    x, y, z = rv[:, 0], rv[:, 1], rv[:, 2]
    angle = np.sqrt(x * x + y * y + z * z)
    small = angle <= 1e-3
    a2 = angle * angle
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(small, 0.5 - a2 / 48 + a2 * a2 / 3840, np.sin(angle / 2) / angle)
    qx, qy, qz, qw = x * scale, y * scale, z * scale, np.cos(angle / 2)
    x2, y2, z2, w2 = qx * qx, qy * qy, qz * qz, qw * qw
    xy, zw, xz, yw, yz, xw = qx * qy, qz * qw, qx * qz, qy * qw, qy * qz, qx * qw
    M = np.stack([x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw),
                  2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw),
                  2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2], axis=1).reshape(-1, 3, 3)
    return np.asarray(np.einsum("ijk,k->ij", M, d0), dtype=np.float64)

# -- fast exact replicas of scipy's CubicSpline (not-a-knot) and PchipInterpolator ---------------
# scipy's constructors spend ~0.2-0.4 ms per call on input checks and PPoly set-up, which
# dominated the long-gap path (several splines per gap and pseudo-gap). These do the same
# arithmetic in the same order (slopes from LAPACK ``gtsv`` on the same banded system, the same
# PPoly coefficients and power-sum evaluation), so the values match scipy's; anything unusual
# (fewer than 4 / 2 points, non-finite input) goes to scipy itself.

_GTSV = get_lapack_funcs(("gtsv",), (np.zeros(1),))[0]


def _hermite_eval(x: NDArray[np.float64], y: NDArray[np.float64], dydx: NDArray[np.float64],
                  xq: NDArray[np.float64]) -> NDArray[np.float64]:
    """:class:`scipy.interpolate.CubicHermiteSpline` ``(x, y, dydx)(xq)`` for ``(n, d)`` ``y``."""
    i = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, x.size - 2)
    dx = (x[1:] - x[:-1])[i][:, None]
    y0 = y[i]
    slope = (y[i + 1] - y0) / dx
    d0 = dydx[i]
    t = (d0 + dydx[i + 1] - 2 * slope) / dx
    c0 = t / dx
    c1 = (slope - d0) / dx - t
    s = (xq - x[i])[:, None]
    z2 = s * s
    return ((y0 + d0 * s) + c1 * z2) + c0 * (z2 * s)


def cubic_spline_at(x: NDArray[np.float64], y: NDArray[np.float64], xq: NDArray[np.float64]
                    ) -> NDArray[np.float64]:
    """``CubicSpline(x, y, axis=0)(xq)`` (not-a-knot) for ``(n, d)`` ``y``, without its overhead."""
    n = x.size
    if n < 4 or y.ndim != 2 or not (np.isfinite(x).all() and np.isfinite(y).all()):
        return np.asarray(CubicSpline(x, y, axis=0)(xq), dtype=np.float64)
    dx = np.diff(x)
    if (dx <= 0).any():
        return np.asarray(CubicSpline(x, y, axis=0)(xq), dtype=np.float64)
    dxr = dx[:, None]
    slope = np.diff(y, axis=0) / dxr
    diag = np.empty(n)
    diag[1:-1] = 2 * (dx[:-1] + dx[1:])
    du = np.empty(n - 1)
    du[1:] = dx[:-1]
    dl = np.empty(n - 1)
    dl[:-1] = dx[1:]
    b = np.empty_like(y)
    b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    diag[0] = dx[1]
    du[0] = x[2] - x[0]
    d = x[2] - x[0]
    b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
    diag[-1] = dx[-2]
    dl[-1] = x[-1] - x[-3]
    d = x[-1] - x[-3]
    b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    _, _, _, s, info = _GTSV(dl, diag, du, b, 1, 1, 1, 1)
    if info != 0:
        return np.asarray(CubicSpline(x, y, axis=0)(xq), dtype=np.float64)
    return _hermite_eval(x, y, s, xq)


def _pchip_edge(h0: Any, h1: Any, m0: NDArray[np.float64], m1: NDArray[np.float64]
                ) -> NDArray[np.float64]:
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    mask = np.sign(d) != np.sign(m0)
    mask2 = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3. * np.abs(m0))
    mmm = (~mask) & mask2
    d[mask] = 0.
    d[mmm] = 3. * m0[mmm]
    return d


def pchip_at(x: NDArray[np.float64], y: NDArray[np.float64], xq: NDArray[np.float64]
             ) -> NDArray[np.float64]:
    """``PchipInterpolator(x, y, axis=0)(xq)`` for ``(n, d)`` ``y``, without its overhead."""

    n = x.size
    if n < 3 or y.ndim != 2 or not (np.isfinite(x).all() and np.isfinite(y).all()) \
            or (np.diff(x) <= 0).any():
        return np.asarray(PchipInterpolator(x, y, axis=0)(xq), dtype=np.float64)
    xv = x[:, None]
    hk = xv[1:] - xv[:-1]
    mk = (y[1:] - y[:-1]) / hk
    smk = np.sign(mk)
    condition = (smk[1:] != smk[:-1]) | (mk[1:] == 0) | (mk[:-1] == 0)
    w1 = 2 * hk[1:] + hk[:-1]
    w2 = hk[1:] + 2 * hk[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
    dk = np.zeros_like(y)
    dk[1:-1][condition] = 0.0
    dk[1:-1][~condition] = 1.0 / whmean[~condition]
    dk[0] = _pchip_edge(hk[0], hk[1], mk[0], mk[1])
    dk[-1] = _pchip_edge(hk[-1], hk[-2], mk[-1], mk[-2])
    return _hermite_eval(x, y, dk, xq)



def smoothstep(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``3w^2 - 2w^3``: 0 and 1 at the ends with zero slope (a velocity-preserving blend)."""
    return w * w * (3.0 - 2.0 * w)


def _edge_velocity(x: NDArray[np.float64], t: NDArray[np.float64], t_edge: float,
                   fit: str) -> NDArray[np.float64]:
    """Velocity ``(3,)`` of the observed run ``x`` ``(k, 3)`` at times ``t`` ``(k,)``, at ``t_edge``.

    ``fit="linear"``: the least-squares slope of the run (robust, lags a turning motion);
    ``fit="quadratic"``: the derivative at ``t_edge`` of a least-squares parabola (needs 4+ frames,
    falls back to the slope)."""
    tc = t - t_edge
    if fit == "quadratic" and x.shape[0] >= 4:
        a = np.stack([np.ones_like(tc), tc, tc * tc], axis=1)
        coef = np.linalg.lstsq(a, x, rcond=None)[0]
        return np.asarray(coef[1], dtype=np.float64)
    tm = tc - tc.mean()
    return np.asarray((tm @ (x - x.mean(axis=0))) / float(tm @ tm), dtype=np.float64)


def _fade(tt: NDArray[np.float64], big_t: float, h: float) -> NDArray[np.float64]:
    """``T * g(tt / T) / (g(h / T) / (h / T))`` with ``g(s) = s - 3 s**3 + 2 s**4``: zero at 0 and at
    ``T``, slope 1 and no curvature at 0 (so the two filled steps next to the edge both get the
    correction: no step at an end edge either), slope 0 at ``T``; scaled so that the first step
    (``tt = h``) gets exactly ``h``."""
    s = tt / big_t
    s1 = h / big_t
    return np.asarray(big_t * (s - 3.0 * s**3 + 2.0 * s**4) / (1.0 - 3.0 * s1**2 + 2.0 * s1**3),
                      dtype=np.float64)


def _shrink(m: NDArray[np.float64], x: NDArray[np.float64], t: NDArray[np.float64],
            deadband: float) -> NDArray[np.float64]:
    """``m`` shortened by ``deadband`` times the scatter of the velocities of ``x`` (0 if shorter)."""
    if deadband <= 0 or x.shape[0] < 3:
        return m
    v = np.diff(x, axis=0) / np.diff(t)[:, None]
    tau = deadband * float(np.sqrt(np.mean(np.sum((v - v.mean(axis=0)) ** 2, axis=1))))
    size = float(np.sqrt(m @ m))
    return m * max(0.0, 1.0 - tau / size) if size > 0 else m


def c1_edges(est: NDArray[np.float64], observed: NDArray[np.bool_], wrote: NDArray[np.bool_],
             time: NDArray[np.float64], /, *, fade_s: float = 0.15, n_obs: int = 5,
             fit: str = "linear", deadband: float = 1.0) -> NDArray[np.float64]:
    """Remove the velocity step where a filled span meets the observed data (in place; returns ``est``).

    For each run ``[a, b)`` of ``wrote[:, j]`` (2+ frames) and each edge with 2+ observed frames
    beside it, the velocity of the observed data at the edge is estimated from up to ``n_obs``
    observed frames (``fit``, see :func:`_edge_velocity`) and the mismatch ``m`` with the fill's
    step across the edge is removed by the offset ``m * _fade(tau)`` (``tau`` the time from the
    edge's observed frame, ``T`` the fade: ``min(fade_s, about half the span)``): zero at the
    observed frame and at ``T``, so observed samples and the fill beyond ``T`` are untouched; the
    first filled step gets exactly the observed velocity and, the offset having no curvature at
    the edge, so does (nearly) the second. Its largest value is at most about ``0.3 * |m| * T``
    (``|m| * h`` for the shortest fades, ``h`` one frame): the correction moves the fill only as
    far as the mismatch implies.
    ``observed`` ``(n_frames, n_joints)`` marks the samples that are data (not filled, not missing).
    Only the part of ``|m|`` above ``deadband`` times the observed velocity's own scatter (the RMS
    deviation of its frame-to-frame velocities from their mean, 3+ observed frames) is removed: a
    fill whose edge step is within the data's noise is left alone.
    """
    from ..flags import runs

    n = est.shape[0]
    if n < 3:
        return est
    dt = float(np.median(np.diff(time)))
    lmax = max(2, int(round(fade_s / dt))) if dt > 0 else 2
    for j in np.flatnonzero(wrote.any(axis=0)):
        col_obs = observed[:, j]
        for a, b in runs(wrote[:, j]):
            span = b - a
            if span < 2:
                continue
            fl = min(lmax, span // 2 + 1)
            if fl < 2:
                continue
            # start edge: observed frames ending at a - 1
            if a >= 2 and col_obs[a - 1] and col_obs[a - 2]:
                lo = a - 1
                while lo > 0 and lo > a - n_obs and col_obs[lo - 1]:
                    lo -= 1
                ta = time[a - 1]
                v_obs = _edge_velocity(est[lo:a, j], time[lo:a], 0.5 * (ta + time[a]), fit)
                h = time[a] - ta
                m = _shrink(v_obs - (est[a, j] - est[a - 1, j]) / h, est[lo:a, j], time[lo:a], deadband)
                tt = time[a:a + fl - 1] - ta
                big_t = time[a - 1 + fl] - ta
                est[a:a + fl - 1, j] += _fade(tt, big_t, h)[:, None] * m[None, :]
            # end edge: observed frames starting at b
            if b + 1 < n and col_obs[b] and col_obs[b + 1]:
                hi = b + 1
                while hi < n and hi < b + n_obs and col_obs[hi]:
                    hi += 1
                tb = time[b]
                v_obs = _edge_velocity(est[b:hi, j], time[b:hi], 0.5 * (tb + time[b - 1]), fit)
                h = tb - time[b - 1]
                m = _shrink(v_obs - (est[b, j] - est[b - 1, j]) / h, est[b:hi, j], time[b:hi], deadband)
                tt = tb - time[b - fl + 1:b]
                big_t = tb - time[b - fl]
                est[b - fl + 1:b, j] -= _fade(tt, big_t, h)[:, None] * m[None, :]
    return est
