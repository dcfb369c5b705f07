"""Savitzky-Golay smoothing (``scipy.signal.savgol_filter``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import savgol_filter

from .._errors import check_param
from . import register
from ._base import SmoothMethod

__all__ = ["SavGol"]


@register
@dataclass(frozen=True, kw_only=True)
class SavGol(SmoothMethod):
    """Local least-squares polynomial of degree ``polyorder`` over ``window`` frames.

    Parameters
    ----------
    window
        Odd number of frames, > ``polyorder``.
    polyorder
        Degree of the local polynomial; a polynomial of this degree passes through unchanged.

    Notes
    -----
    Frame-based (assumes even spacing). Ends use scipy's ``mode="interp"`` (a polynomial fitted to the
    last window). A run shorter than ``window`` uses the largest odd window that fits and is still
    > ``polyorder``; a run too short for that is returned unchanged.
    """

    name = "savgol"
    summary = "Savitzky-Golay local polynomial (window frames, polyorder)"
    window: int = 9
    polyorder: int = 3

    def validate(self) -> None:
        check_param("SavGol", "window", self.window,
                    isinstance(self.window, int) and not isinstance(self.window, bool)
                    and self.window >= 3 and self.window % 2 == 1, "an odd int >= 3")
        check_param("SavGol", "polyorder", self.polyorder,
                    isinstance(self.polyorder, int) and not isinstance(self.polyorder, bool)
                    and 0 <= self.polyorder < self.window, f"an int in [0, window) = [0, {self.window})")

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        x = np.asarray(values, dtype=np.float64)
        n = x.shape[0]
        w = min(self.window, n if n % 2 == 1 else n - 1)
        if w <= self.polyorder or w < 3:
            return np.array(x, copy=True)
        out: NDArray[np.float64] = savgol_filter(x, w, self.polyorder, axis=0, mode="interp")
        return out
