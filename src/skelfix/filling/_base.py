"""The contract every fill method follows, and small helpers for writing one.

A fill method is a parameter class: ``__init__`` only stores keyword parameters (a frozen
``dataclass(kw_only=True)``), :meth:`FillMethod.validate` rejects bad values with the standard
message, and :meth:`FillMethod.fill_array` does the work on plain arrays. The driver
:func:`skelfix.filling.fill` decides *which* samples may be written (``fillable``: the NaN runs that
are short enough and have observed data on both sides) and keeps only those from the method's output,
so no method can change an observed sample or fill past ``max_gap_s``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .._registry import ParamClass
from ..flags import runs
from ..skeleton import Skeleton

__all__ = ["FillMethod", "gaps", "Gap"]


@dataclass(frozen=True)
class Gap:
    """One run of missing frames of one joint: frames ``start .. stop-1`` (stop exclusive)."""

    joint: int
    start: int
    stop: int

    @property
    def n_frames(self) -> int:
        return self.stop - self.start


def gaps(fillable: NDArray[np.bool_], /) -> list[Gap]:
    """Every gap in a ``(n_frames, n_joints)`` mask, joint by joint, in time order."""
    out: list[Gap] = []
    for j in np.flatnonzero(fillable.any(axis=0)):   # joints with no gap cost nothing
        out.extend(Gap(int(j), a, b) for a, b in runs(fillable[:, j]))
    return out


@dataclass(frozen=True, kw_only=True)
class FillMethod(ParamClass):
    """Base class of fill methods. Subclasses set ``name`` and implement :meth:`fill_array`."""

    #: True when the method needs a skeleton hierarchy (bone-based methods)
    needs_hierarchy: ClassVar[bool] = False

    def fill_array(
        self,
        positions: NDArray[np.float64],
        time: NDArray[np.float64],
        /,
        *,
        fillable: NDArray[np.bool_],
        skeleton: Skeleton,
    ) -> NDArray[np.float64]:
        """Estimates for the ``fillable`` samples.

        Parameters
        ----------
        positions
            ``(n_frames, n_joints, 3)`` metres, NaN where missing (a private copy: the method may
            write into it).
        time
            ``(n_frames,)`` seconds.
        fillable
            ``(n_frames, n_joints)``: the samples the driver will take from the result. Every
            fillable sample is NaN in ``positions``; other NaN samples must stay unknown.
        skeleton
            The joint set and hierarchy.

        Returns
        -------
        ndarray
            ``(n_frames, n_joints, 3)``; only the fillable entries are read. NaN there means "could
            not estimate" and the sample stays missing.
        """
        raise NotImplementedError
