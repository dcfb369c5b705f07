"""Linear interpolation across each gap, per coordinate: the simplest baseline."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..skeleton import Skeleton
from . import register
from ._base import FillMethod, gaps


@register
@dataclass(frozen=True, kw_only=True)
class Linear(FillMethod):
    """Straight line between the observed samples on either side of each gap (in time)."""

    name = "linear"
    summary = "per-coordinate linear interpolation between the gap's edges"

    def fill_array(self, positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                   fillable: NDArray[np.bool_], skeleton: Skeleton) -> NDArray[np.float64]:
        out = positions
        for g in gaps(fillable):
            a, b = g.start - 1, g.stop
            t0, t1 = time[a], time[b]
            w = ((time[g.start:g.stop] - t0) / (t1 - t0))[:, None]
            out[g.start:g.stop, g.joint] = (1 - w) * positions[a, g.joint] + w * positions[b, g.joint]
        return out
