"""Cubic interpolation across gaps, per coordinate: ``pchip`` and ``spline``.

These are the fills the established toolkits ship: Kinetics Toolkit's
``TimeSeries.fill_missing_samples(method="pchip" | "cubic")``, the MoCap Toolbox's ``mcfillgaps``
(cubic spline through the observed samples) and Qualisys Track Manager's polynomial gap fill. Each
joint's coordinates are interpolated in time through *all* of that joint's known samples (the
toolkits fit the whole trajectory, not a window), and only the fillable samples are kept by the
driver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline, PchipInterpolator

from .._errors import check_param
from ..skeleton import Skeleton
from . import register
from ._base import FillMethod


def _interpolate(kind: str, positions: NDArray[np.float64], time: NDArray[np.float64],
                 fillable: NDArray[np.bool_], bc_type: str = "not-a-knot") -> NDArray[np.float64]:
    out = positions
    known = ~np.isnan(positions[..., 0])
    for j in np.flatnonzero(fillable.any(axis=0)):
        k = known[:, j]
        if k.sum() < 2:
            continue
        tk, xk = time[k], positions[k, j]
        want = fillable[:, j]
        if kind == "pchip":
            f = PchipInterpolator(tk, xk, axis=0, extrapolate=False)
        elif k.sum() < 4 and bc_type == "not-a-knot":
            f = CubicSpline(tk, xk, axis=0, bc_type="natural", extrapolate=False)
        else:
            f = CubicSpline(tk, xk, axis=0, bc_type=bc_type, extrapolate=False)
        out[want, j] = f(time[want])
    return out


@register
@dataclass(frozen=True, kw_only=True)
class Pchip(FillMethod):
    """Piecewise cubic Hermite (shape-preserving, no overshoot) through the joint's known samples.

    Notes
    -----
    Uses :class:`scipy.interpolate.PchipInterpolator` on each joint's known samples (NaN samples
    are left out of the fit). Gaps are bridged; nothing is extrapolated.
    """

    name = "pchip"
    summary = "per-coordinate shape-preserving cubic (PCHIP) through the known samples"

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        return _interpolate("pchip", positions, time, fillable)


@register
@dataclass(frozen=True, kw_only=True)
class Spline(FillMethod):
    """Interpolating cubic spline (C2) through the joint's known samples.

    Parameters
    ----------
    bc_type
        End conditions of :class:`scipy.interpolate.CubicSpline`: ``"not-a-knot"`` (the MATLAB
        ``spline``/``interp1`` default the MoCap Toolbox uses) or ``"natural"``.

    Notes
    -----
    With fewer than four known samples a natural spline is used.
    """

    name = "spline"
    summary = "per-coordinate interpolating cubic spline through the known samples"
    bc_type: Literal["not-a-knot", "natural"] = "not-a-knot"

    def validate(self) -> None:
        check_param("spline", "bc_type", self.bc_type, self.bc_type in ("not-a-knot", "natural"),
                    "'not-a-knot' or 'natural'")

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        return _interpolate("spline", positions, time, fillable, self.bc_type)
