"""The One Euro filter (Casiez, Roussel & Vogel, CHI 2012)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from . import register
from ._base import SmoothMethod

__all__ = ["OneEuro"]


def _alpha(cutoff_hz: float, dt: float) -> float:
    tau = 1.0 / (2.0 * math.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / dt)


@register
@dataclass(frozen=True, kw_only=True)
class OneEuro(SmoothMethod):
    """Speed-adaptive low-pass filter: smooth when slow, responsive when fast.

    Each step low-passes the sample with cutoff ``min_cutoff + beta * |speed|``, the speed itself
    low-passed at ``d_cutoff``; the smoothing factor uses the real time step, ``α = 1 / (1 + τ/Δt)``,
    ``τ = 1 / (2π f_c)``. The speed is the norm of the 3-D velocity, so x, y and z share one cutoff.

    Parameters
    ----------
    min_cutoff
        Hz, the cutoff at rest (lower = less jitter, more lag).
    beta
        s/m, how fast the cutoff rises with speed (higher = less lag on fast motion).
    d_cutoff
        Hz, cutoff of the speed estimate (1 Hz in the paper).

    Notes
    -----
    Causal. With ``beta = 0`` it is a first-order low-pass at ``min_cutoff``.
    """

    name = "one_euro"
    summary = "One Euro filter (Casiez et al. 2012): min_cutoff, beta, d_cutoff"
    causal: ClassVar[bool] = True
    min_cutoff: float = 1.0
    beta: float = 0.5
    d_cutoff: float = 1.0

    def validate(self) -> None:
        def pos(v: object) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0

        check_param("OneEuro", "min_cutoff", self.min_cutoff, pos(self.min_cutoff), "a float > 0 (Hz)")
        check_param("OneEuro", "beta", self.beta,
                    isinstance(self.beta, (int, float)) and not isinstance(self.beta, bool)
                    and math.isfinite(self.beta) and self.beta >= 0, "a float >= 0")
        check_param("OneEuro", "d_cutoff", self.d_cutoff, pos(self.d_cutoff), "a float > 0 (Hz)")

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        x = np.asarray(values, dtype=np.float64)
        n = x.shape[0]
        out = np.empty_like(x)
        if n == 0:
            return out
        out[0] = x[0]
        dx = np.zeros(3)
        for i in range(1, n):
            dt = float(time[i] - time[i - 1])
            a_d = _alpha(self.d_cutoff, dt)
            dx = a_d * (x[i] - out[i - 1]) / dt + (1.0 - a_d) * dx
            cutoff = self.min_cutoff + self.beta * float(np.sqrt(dx @ dx))
            a = _alpha(cutoff, dt)
            out[i] = a * x[i] + (1.0 - a) * out[i - 1]
        return out
