"""The contract every fill method follows, and small helpers for writing one.

A fill method is a parameter class: ``__init__`` only stores keyword parameters (a frozen
``dataclass(kw_only=True)``), :meth:`FillMethod.validate` rejects bad values with the standard
message, and :meth:`FillMethod.fill_array` does the work on plain arrays. The driver
:func:`skelfix.filling.fill` decides *which* samples may be written (``fillable``: the NaN runs that
are short enough and have observed data on both sides) and keeps only those from the method's output,
so no method can change an observed sample or fill past ``max_gap_s``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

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
    out = []
    for j in np.flatnonzero(fillable.any(axis=0)):   # joints with no gap cost nothing
        out.extend(Gap(int(j), a, b) for a, b in runs(fillable[:, j]))
    return out


@dataclass(frozen=True, kw_only=True)
class FillMethod:
    """Base class of fill methods. Subclasses set ``name`` and implement :meth:`fill_array`."""

    name: ClassVar[str] = ""
    #: one line for ``--help`` and the docs
    summary: ClassVar[str] = ""
    #: True when the method needs a skeleton hierarchy (bone-based methods)
    needs_hierarchy: ClassVar[bool] = False

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise :class:`~skelfix.ParameterError` (via ``check_param``) for a bad parameter."""

    def get_params(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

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

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"
