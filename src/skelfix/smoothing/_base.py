"""The contract every smoothing method follows.

A smoother is a parameter class like a fill method. It implements :meth:`SmoothMethod.smooth_run`
on one run of consecutive present samples of one joint (``(n, 3)`` values, ``(n,)`` times); the
driver :func:`skelfix.smoothing.smooth` splits every joint's trajectory at its NaN gaps, so no method
ever sees a NaN (scipy filters would spread it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .._registry import ParamClass

__all__ = ["SmoothMethod"]


@dataclass(frozen=True, kw_only=True)
class SmoothMethod(ParamClass):
    """Base class of smoothing methods. Subclasses set ``name`` and implement :meth:`smooth_run`."""

    #: True if the output at frame i depends only on frames <= i (usable live)
    causal: ClassVar[bool] = False

    def smooth_run(self, values: NDArray[np.float64], time: NDArray[np.float64], /) -> NDArray[np.float64]:
        """Smoothed ``(n, 3)`` values of one gap-free run (n >= 1)."""
        raise NotImplementedError
