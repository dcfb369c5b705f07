"""Kinect's Holt double-exponential joint filter with the SDK's smoothing presets."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from . import register
from ._base import SmoothMethod

__all__ = ["Holt", "PRESETS"]

#: ``TransformSmoothParameters`` presets of the Kinect for Windows SDK documentation ("Joint
#: filtering" / skeletal joint smoothing white paper, Azimi): (smoothing, correction, prediction,
#: jitter_radius_m, max_deviation_radius_m). "default" is also what the SDK uses when smoothing is
#: enabled without parameters ("some smoothing with little latency").
PRESETS: Mapping[str, tuple[float, float, float, float, float]] = {
    "default": (0.5, 0.5, 0.5, 0.05, 0.04),
    "smooth": (0.5, 0.1, 0.5, 0.1, 0.1),
    "very_smooth": (0.7, 0.3, 1.0, 1.0, 1.0),
}


def _holt_run(x: NDArray[np.float64], smoothing: float, correction: float, prediction: float,
              jitter: float, max_dev: float) -> NDArray[np.float64]:
    n = x.shape[0]
    out = np.empty_like(x)
    filt = x[0].copy()
    trend = np.zeros(3)
    out[0] = x[0]
    for i in range(1, n):
        raw = x[i]
        if i == 1:
            new = 0.5 * (raw + x[0])
            trend = (new - filt) * correction + trend * (1.0 - correction)
        else:
            diff = raw - filt
            dist = float(np.sqrt(diff @ diff))
            if jitter > 0 and dist <= jitter:  # small moves are pulled toward the previous estimate
                raw = raw * (dist / jitter) + filt * (1.0 - dist / jitter)
            new = raw * (1.0 - smoothing) + (filt + trend) * smoothing
            trend = (new - filt) * correction + trend * (1.0 - correction)
        filt = new
        pred = filt + trend * prediction
        dev = pred - x[i]
        dlen = float(np.sqrt(dev @ dev))
        if dlen > max_dev:  # never let the output stray too far from the measurement
            pred = pred * (max_dev / dlen) + x[i] * (1.0 - max_dev / dlen)
        out[i] = pred
    return out


@register
@dataclass(frozen=True, kw_only=True)
class Holt(SmoothMethod):
    """Holt double-exponential smoothing as in the Kinect SDK's ``KinectJointFilter``.

    Parameters
    ----------
    preset
        ``"default"``, ``"smooth"`` or ``"very_smooth"`` (:data:`PRESETS`); the five parameters below
        override it one by one when given.
    smoothing
        [0, 1): weight of the previous estimate (higher = smoother, more lag).
    correction
        [0, 1]: how fast the trend follows the data.
    prediction
        >= 0: frames of trend added to the output (counteracts lag, can overshoot).
    jitter_radius_m
        Moves smaller than this are damped in proportion to their size (0 = off).
    max_deviation_radius_m
        The output never strays farther than this from the raw sample.

    Notes
    -----
    Causal, frame-based (the SDK filter ignores time stamps; a dropped frame is one step). With
    ``prediction=0``, ``jitter_radius_m=0`` and a large ``max_deviation_radius_m`` it is plain Holt
    linear smoothing, which follows a straight line with no steady-state error.
    """

    name = "holt"
    summary = "Kinect SDK Holt double-exponential filter (presets default/smooth/very_smooth)"
    causal: ClassVar[bool] = True
    preset: str = "default"
    smoothing: float | None = None
    correction: float | None = None
    prediction: float | None = None
    jitter_radius_m: float | None = None
    max_deviation_radius_m: float | None = None

    def validate(self) -> None:
        check_param("Holt", "preset", self.preset, self.preset in PRESETS, f"one of {sorted(PRESETS)}")

        def num(v: object) -> bool:
            return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v))

        for name, ok, expected in (
            ("smoothing", num(self.smoothing) and (self.smoothing is None or 0 <= self.smoothing < 1),
             "a float in [0, 1) or None"),
            ("correction", num(self.correction) and (self.correction is None or 0 <= self.correction <= 1),
             "a float in [0, 1] or None"),
            ("prediction", num(self.prediction) and (self.prediction is None or self.prediction >= 0),
             "a float >= 0 or None"),
            ("jitter_radius_m", num(self.jitter_radius_m)
             and (self.jitter_radius_m is None or self.jitter_radius_m >= 0), "a float >= 0 or None"),
            ("max_deviation_radius_m", num(self.max_deviation_radius_m)
             and (self.max_deviation_radius_m is None or self.max_deviation_radius_m > 0),
             "a float > 0 or None"),
        ):
            check_param("Holt", name, getattr(self, name), bool(ok), expected)

    def resolved(self) -> tuple[float, float, float, float, float]:
        """The five effective parameters (preset overridden by the explicit ones)."""
        base = PRESETS[self.preset]
        given = (self.smoothing, self.correction, self.prediction, self.jitter_radius_m,
                 self.max_deviation_radius_m)
        s, c, p, j, m = (float(b if g is None else g) for g, b in zip(given, base, strict=True))
        return s, c, p, j, m

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        if values.shape[0] < 2:
            return np.array(values, copy=True)
        return _holt_run(np.asarray(values, dtype=np.float64), *self.resolved())
