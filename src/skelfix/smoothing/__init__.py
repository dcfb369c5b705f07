"""Smoothing: the registry of smoothing methods and the :func:`smooth` driver."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import check_param
from .._registry import Registry
from ..flags import runs
from ..motion import Motion
from ._base import SmoothMethod

__all__ = ["smooth", "methods", "get_method", "register", "SmoothMethod"]

_MODULES = ("mean", "holt", "one_euro", "butterworth", "savgol")
_REGISTRY: Registry[SmoothMethod] = Registry(__name__, _MODULES, base=SmoothMethod, caller="smooth",
                                             kind="Smoothing method")


def register(cls: type[SmoothMethod]) -> type[SmoothMethod]:
    """Class decorator adding a smoothing method to the registry under ``cls.name``."""
    return _REGISTRY.register(cls)


def methods() -> dict[str, type[SmoothMethod]]:
    """Registered smoothing methods by name."""
    return _REGISTRY.all()


def get_method(method: str | SmoothMethod, /, **params: Any) -> SmoothMethod:
    """An instance of the smoother called ``method`` with ``params`` (or ``method`` itself)."""
    return _REGISTRY.get(method, **params)


def smooth_array(positions: NDArray[np.float64], time: NDArray[np.float64], /, *,
                 method: SmoothMethod, where: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
    """Smooth every joint's gap-free runs; ``where`` (n_frames, n_joints) limits which samples change."""
    out = np.array(positions, copy=True)
    present = ~np.isnan(positions[..., 0])
    for j in range(positions.shape[1]):
        for a, b in runs(present[:, j]):
            out[a:b, j] = method.smooth_run(positions[a:b, j], time[a:b])
    if where is not None:
        out = np.where(where[..., None], out, positions)
    return out


def smooth(motion: Motion, /, *, method: str | SmoothMethod = "mean", only_filled: bool = False,
           **params: Any) -> Motion:
    """Smooth the trajectories of ``motion``.

    Parameters
    ----------
    motion
        Input; not modified.
    method
        A registered smoother (see :func:`methods`) or an instance.
    only_filled
        When True only samples marked ``filled`` may change (observed data stays bit-identical).
    **params
        The method's parameters.

    Notes
    -----
    Each run of present samples is filtered on its own; NaN samples stay NaN.
    """
    check_param("smooth", "only_filled", only_filled, isinstance(only_filled, bool), "a bool")
    m = get_method(method, **params)
    where = motion.filled if only_filled else None
    out = smooth_array(motion.positions, motion.time, method=m, where=where)
    return motion.replace(positions=out, op="smooth",
                          params={"method": m.name, "only_filled": only_filled, **m.get_params()})
