"""Zero-phase Butterworth low-pass (``scipy.signal.sosfiltfilt``), the biomechanics standard."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, sosfiltfilt

from .._errors import ParameterError, check_param
from . import register
from ._base import SmoothMethod

__all__ = ["Butterworth"]


@register
@dataclass(frozen=True, kw_only=True)
class Butterworth(SmoothMethod):
    """Butterworth low-pass run forwards and backwards (no phase lag).

    Parameters
    ----------
    cutoff_hz
        The -3 dB frequency of the *whole* zero-phase filter. A Butterworth applied twice would be
        -6 dB at its design cutoff, so the design cutoff is raised (Winter's correction, *Biomechanics
        and Motor Control of Human Movement*, §3.4.4.3, done exactly for the bilinear-transform
        filter: ``tan(π f_d/fs) = tan(π f_c/fs) / (√2 − 1)^(1/(2·order))``) so that the combined
        response is -3 dB at ``cutoff_hz``.
    order
        Order of the single-pass design (the combined filter has twice this order).

    Notes
    -----
    The sampling rate is 1 / the median time step of the run (Kinect drops frames; the filter assumes
    even spacing). Runs are padded by odd reflection, at most ``n - 1`` samples; runs of fewer than
    ``3 * order + 1`` samples are returned unfiltered (too short to filter without the edge transient
    dominating). A ``cutoff_hz`` at or above the run's Nyquist frequency raises ParameterError.
    """

    name = "butterworth"
    summary = "zero-phase Butterworth low-pass (sosfiltfilt), -3 dB at cutoff_hz"
    cutoff_hz: float = 6.0
    order: int = 2

    def validate(self) -> None:
        check_param("Butterworth", "cutoff_hz", self.cutoff_hz,
                    isinstance(self.cutoff_hz, (int, float)) and not isinstance(self.cutoff_hz, bool)
                    and math.isfinite(self.cutoff_hz) and self.cutoff_hz > 0, "a float > 0 (Hz)")
        check_param("Butterworth", "order", self.order,
                    isinstance(self.order, int) and not isinstance(self.order, bool) and 1 <= self.order <= 8,
                    "an int in 1..8")

    def min_samples(self) -> int:
        return 3 * self.order + 1

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        x = np.asarray(values, dtype=np.float64)
        n = x.shape[0]
        if n < self.min_samples():
            return np.array(x, copy=True)
        fs = 1.0 / float(np.median(np.diff(time)))
        if self.cutoff_hz >= 0.5 * fs:
            raise ParameterError(
                f"The 'cutoff_hz' parameter of Butterworth must be below the Nyquist frequency of the "
                f"data ({0.5 * fs:.3g} Hz). Got {self.cutoff_hz!r} instead."
            )
        # digital Butterworth: |H|^2 = 1 / (1 + (tan(pi f/fs) / tan(pi f_d/fs))^(2n)); twice applied,
        # |H|^2 = 1/sqrt(2) at cutoff_hz when tan(pi f_d/fs) = tan(pi f_c/fs) / (sqrt(2)-1)^(1/(2n))
        warped = math.tan(math.pi * self.cutoff_hz / fs) / (math.sqrt(2.0) - 1.0) ** (1.0 / (2 * self.order))
        design = fs / math.pi * math.atan(warped)
        sos = butter(self.order, design, btype="low", fs=fs, output="sos")
        default_pad = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
        out: NDArray[np.float64] = sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=min(default_pad, n - 1))
        return out
