"""Centred moving mean, the paper's formula (13)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d

from .._errors import check_param
from . import register
from ._base import SmoothMethod


@register
@dataclass(frozen=True, kw_only=True)
class Mean(SmoothMethod):
    """Mean of the ``window`` samples centred on each sample (formula 13: x̄ = (1/m) Σ x_i).

    At the ends of a run the window is mirrored (scipy ``uniform_filter1d``, mode ``nearest``).
    """

    name = "mean"
    summary = "centred moving mean over `window` frames (paper formula 13)"
    window: int = 5

    def validate(self) -> None:
        check_param("Mean", "window", self.window,
                    isinstance(self.window, int) and self.window >= 1 and self.window % 2 == 1,
                    "an odd int >= 1")

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        if values.shape[0] < 2 or self.window == 1:
            return np.array(values, copy=True)
        return uniform_filter1d(values, size=min(self.window, values.shape[0] | 1), axis=0, mode="nearest")
