"""``dsra``: the paper's fusion (Step 7, formulas 10-12) of the static and dynamic estimates.

For each gap of each bone, a weighted least-squares polynomial (formula 10, loss 11, normal
equations 12) is fitted, per coordinate of the bone's unit direction in the body-attached frame,
through

* the valid frames around the gap (weight 1),
* the static estimate inside the gap (weight ``weight_static``),
* the dynamic estimate inside the gap (weight ``weight_dynamic``);

the paper's "weighted superposition". The degree is chosen per gap, not fixed: every degree in
``degrees`` is fitted and the one with the smallest leave-one-out (PRESS) error on the valid
context frames wins. The fitted curve is then shifted so it meets the observed directions at both
edges exactly (the residual at each edge fades out linearly across the gap), normalised, and placed
at the calibrated bone length from the parent. Observed samples are never changed.

:meth:`DSRA.components` returns the static, dynamic and fused estimates separately, for plotting
the paper's Fig. 8.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from ..skeleton import Skeleton
from . import register
from ._base import FillMethod
from ._kinematics import (
    BoneGap,
    Frame,
    Length,
    bone_fill,
    local_spline_dirs,
    static_dirs,
    world_spline_dirs,
)
from .dynamic import dynamic_dirs

__all__ = ["DSRA", "weighted_polyfit", "fit_degree_press"]


def weighted_polyfit(x: NDArray[np.float64], y: NDArray[np.float64], w: NDArray[np.float64],
                     degree: int) -> NDArray[np.float64]:
    """Coefficients ``a_0..a_k`` (lowest first) minimising ``sum w_i (y_i - f(x_i))^2``.

    Formulas (10)-(12) of the paper with a weight per sample (the paper's loss is ``w = 1``).
    ``y`` may be ``(m,)`` or ``(m, d)`` (one fit per column). Equivalent to
    ``numpy.polyfit(x, y, degree, w=sqrt(w))[::-1]``.
    """
    V = np.vander(x, degree + 1, increasing=True)
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(V * sw[:, None], (y.T * sw).T, rcond=None)
    return coef


def fit_degree_press(x: NDArray[np.float64], y: NDArray[np.float64], w: NDArray[np.float64],
                     held: NDArray[np.bool_], degrees: Sequence[int]
                     ) -> tuple[int, NDArray[np.float64]]:
    """The degree from ``degrees`` with the smallest leave-one-out error on the ``held`` samples.

    Returns ``(degree, coefficients)``. The leave-one-out residual of a linear least-squares fit is
    ``r_i / (1 - h_ii)`` with ``h`` the weighted hat matrix (PRESS), so no refit is needed.
    """
    best: tuple[float, int, NDArray[np.float64]] | None = None
    sw = np.sqrt(w)
    yw = (y.T * sw).T
    for k in degrees:
        if k + 1 > int((w > 0).sum()) - 1:
            continue
        A = np.vander(x, k + 1, increasing=True) * sw[:, None]
        Q, Rm = np.linalg.qr(A)
        if np.min(np.abs(np.diag(Rm))) < 1e-10:
            continue
        coef = np.linalg.solve(Rm, Q.T @ yw)
        h = (Q * Q).sum(axis=1)
        r = yw - A @ coef
        with np.errstate(divide="ignore", invalid="ignore"):
            loo = r / (1.0 - h)[:, None] if r.ndim == 2 else r / (1.0 - h)
        sel = held & (h < 1.0 - 1e-9)
        if not sel.any():
            continue
        score = float(np.mean(loo[sel] ** 2))
        if best is None or score < best[0] - 1e-15:
            best = (score, k, coef)
    if best is None:
        k = min(degrees)
        return k, weighted_polyfit(x, y, w, k)
    return best[1], best[2]


def fused_dirs(bg: BoneGap, static: NDArray[np.float64], dynamic: NDArray[np.float64], *,
               weight_static: float, weight_dynamic: float, degrees: Sequence[int],
               weight_spline: float = 0.0, hermite: NDArray[np.float64] | None = None,
               weight_hermite: float = 0.0) -> NDArray[np.float64]:
    """Weighted least-squares polynomial through context, static and dynamic estimates."""
    T = bg.tau[bg.i1]
    x_all = bg.tau / T  # 0 at the last frame before the gap, 1 at the first after it
    kc = bg.known
    xg = x_all[bg.gap]
    xs, ys, ws = [x_all[kc], xg, xg], [bg.dirs[kc], static, dynamic], [
        np.ones(int(kc.sum())), np.full(xg.size, weight_static), np.full(xg.size, weight_dynamic)]
    if weight_spline > 0 and bg.spline is not None:
        xs.append(xg)
        ys.append(bg.spline)
        ws.append(np.full(xg.size, weight_spline))
    if weight_hermite > 0 and hermite is not None:
        xs.append(xg)
        ys.append(hermite)
        ws.append(np.full(xg.size, weight_hermite))
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    w = np.concatenate(ws)
    held = np.zeros(x.size, dtype=bool)
    held[: int(kc.sum())] = True
    # centre x for conditioning
    xc = x - 0.5
    _, coef = fit_degree_press(xc, y, w, held, degrees)
    V = np.vander(np.array([-0.5, 0.5, *(xg - 0.5)]), coef.shape[0], increasing=True)
    f = V @ coef
    r0 = bg.dirs[bg.i0] - f[0]
    r1 = bg.dirs[bg.i1] - f[1]
    u = xg[:, None]
    return f[2:] + (1.0 - u) * r0 + u * r1


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=1, keepdims=True)


def pseudo_gaps(bg: BoneGap, margin: int = 4) -> list[tuple[int, int]]:
    """Window spans of the gap's length, just before and just after it, that are fully known.

    Each span and its two edge frames are known, with ``margin`` known frames between it and the
    real gap, so hiding it reproduces the real gap's situation on data whose truth is known.
    """
    m = int(bg.gap.sum())
    n = bg.known.size
    out = []
    stop = bg.i0 - margin
    start = stop - m
    if start >= 1 and bg.known[start - 1:stop + 1].all():
        out.append((start, stop))
    start = bg.i1 + margin + 1
    stop = start + m
    if stop < n and bg.known[start - 1:stop + 1].all():
        out.append((start, stop))
    return out


def validated_dirs(bg: BoneGap, candidates: dict[str, Callable[[BoneGap], NDArray[np.float64]]],
                   *, mode: str, fallback: str) -> tuple[NDArray[np.float64], dict[str, float]]:
    """Each candidate's estimate, weighted by its error on pseudo-gaps cut next to the real gap.

    ``mode="best"`` takes the candidate with the smallest error, ``"blend"`` weights every candidate
    by the inverse square of its error. Returns the directions and the error per candidate (the
    mean chord between unit directions, i.e. the position error per metre of bone).
    """
    spans = pseudo_gaps(bg)
    est = {k: _unit(np.asarray(f(bg), dtype=np.float64)) for k, f in candidates.items()}
    if not spans:
        return est[fallback], {}
    err = {k: 0.0 for k in candidates}
    for a, b in spans:
        sub = bg.hide(a, b)
        truth = bg.dirs[a:b]
        for k, f in candidates.items():
            e = np.linalg.norm(_unit(np.asarray(f(sub), dtype=np.float64)) - truth, axis=1)
            err[k] += float(np.mean(e)) if np.isfinite(e).all() else np.inf
    err = {k: v / len(spans) for k, v in err.items()}
    ok = {k: v for k, v in err.items() if np.isfinite(v) and np.isfinite(est[k]).all()}
    if not ok:
        return est[fallback], err
    if mode == "best":
        return est[min(ok, key=ok.__getitem__)], err
    w = {k: 1.0 / (v * v + 1e-12) for k, v in ok.items()}
    tot = sum(w.values())
    out = sum(w[k] / tot * est[k] for k in ok)
    return np.asarray(out), err


_KINDS = ("fused", "static", "dynamic", "hermite", "wspline", "paper")


@register
@dataclass(frozen=True, kw_only=True)
class DSRA(FillMethod):
    """Dynamic and static two-dimensional regression (the paper's full method).

    Parameters
    ----------
    context_frames
        Valid frames used on each side of a gap; ``None`` = the gap's length, at least 8.
    degrees
        Candidate polynomial degrees; one is chosen per gap by leave-one-out error.
    weight_static, weight_dynamic
        Least-squares weights of the static and dynamic estimates inside the gap (an observed
        frame weighs 1).
    n_fit
        Valid frames per side for the dynamic estimate's angular velocity and acceleration.
    frame
        ``"torso"`` or ``"parent"`` local frame.

    Notes
    -----
    The root joint (and a joint whose parent is unknown inside its gap) is filled per coordinate
    with a cubic spline through the observed context.
    """

    name = "dsra"
    summary = "paper Step 7: weighted least-squares fusion of static, dynamic and observed data"
    needs_hierarchy = True

    context_frames: int | None = None
    degrees: tuple[int, ...] = (2, 3, 4, 5)
    weight_static: float = 0.5
    weight_dynamic: float = 0.5
    weight_spline: float = 0.0
    weight_hermite: float = 0.0
    n_fit: int = 4
    frame: Frame = "torso"
    length: Length = "edges"
    choose: str = "blend"
    only: str = "fused"

    def validate(self) -> None:
        cf = self.context_frames
        check_param("dsra", "context_frames", cf,
                    cf is None or (isinstance(cf, int) and not isinstance(cf, bool) and cf >= 2),
                    "an int >= 2 or None")
        degs = self.degrees
        check_param("dsra", "degrees", degs,
                    isinstance(degs, tuple) and len(degs) > 0
                    and all(isinstance(d, int) and 0 <= d <= 9 for d in degs),
                    "a non-empty tuple of ints in 0..9")
        for nm in ("weight_static", "weight_dynamic", "weight_spline", "weight_hermite"):
            v = getattr(self, nm)
            check_param("dsra", nm, v, isinstance(v, (int, float)) and not isinstance(v, bool)
                        and v >= 0 and np.isfinite(v), "a float >= 0")
        check_param("dsra", "n_fit", self.n_fit,
                    isinstance(self.n_fit, int) and not isinstance(self.n_fit, bool) and self.n_fit >= 2,
                    "an int >= 2")
        check_param("dsra", "frame", self.frame, self.frame in ("torso", "parent", "world"),
                    "'torso', 'parent' or 'world'")
        check_param("dsra", "length", self.length, self.length in ("calibrated", "edges"),
                    "'calibrated' or 'edges'")
        check_param("dsra", "choose", self.choose, self.choose in ("blend", "best", "paper"),
                    "'blend', 'best' or 'paper'")
        check_param("dsra", "only", self.only, self.only in _KINDS, f"one of {_KINDS}")

    def _context(self, m: int) -> int:
        if self.context_frames is not None:
            return self.context_frames
        if self.choose == "paper":
            return max(8, m)
        return 2 * m + 12

    def _estimate(self, bg: BoneGap, kind: str) -> NDArray[np.float64]:
        st = static_dirs(bg)
        if kind == "static":
            return st
        dy = dynamic_dirs(bg, n_fit=self.n_fit)
        if kind == "dynamic":
            return dy
        if kind == "hermite":
            return local_spline_dirs(bg)
        if kind == "wspline":
            return world_spline_dirs(bg)

        def paper(b: BoneGap) -> NDArray[np.float64]:
            return fused_dirs(b, static_dirs(b), dynamic_dirs(b, n_fit=self.n_fit),
                              weight_static=self.weight_static,
                              weight_dynamic=self.weight_dynamic, degrees=self.degrees)

        if self.choose == "paper" or kind == "paper":
            return paper(bg)
        cands = {"static": static_dirs, "hermite": local_spline_dirs,
                 "spline": world_spline_dirs, "paper": paper}
        m = int(bg.gap.sum())
        d, _ = validated_dirs(bg, cands, mode=self.choose,
                              fallback="static" if m >= 15 else "hermite")
        return d

    def _run(self, positions: NDArray[np.float64], time: NDArray[np.float64],
             fillable: NDArray[np.bool_], skeleton: Skeleton, kind: str) -> NDArray[np.float64]:
        return bone_fill(positions, time, fillable=fillable, skeleton=skeleton,
                         estimator=lambda bg: self._estimate(bg, kind),
                         context=self._context, frame=self.frame,
                         with_spline=kind == "fused" and self.weight_spline > 0,
                         length=self.length)

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        return self._run(positions, time, fillable, skeleton, self.only)

    def components(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> dict[str, NDArray[np.float64]]:
        """The static, dynamic and fused estimates, each ``(n_frames, n_joints, 3)``.

        Each is a full root-outward rebuild with that estimate alone (so a child hangs from a parent
        rebuilt the same way); entries outside ``fillable`` are NaN. ``positions`` is not modified.
        """
        pos = np.asarray(positions, dtype=np.float64)
        fillable = np.asarray(fillable, dtype=bool)
        out: dict[str, NDArray[np.float64]] = {}
        for kind in ("static", "dynamic", "fused"):
            est = self._run(np.array(pos, copy=True), np.asarray(time, dtype=np.float64),
                            fillable, skeleton, kind)
            out[kind] = np.where(fillable[..., None], est, np.nan)
        return out
