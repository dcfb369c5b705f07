"""Smoothing: the registry of smoothing methods and the :func:`smooth` driver."""

from __future__ import annotations

from importlib import import_module
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._errors import ParameterError, check_param
from ..flags import runs
from ..motion import Motion
from ._base import SmoothMethod

__all__ = ["smooth", "methods", "get_method", "register", "SmoothMethod"]

_REGISTRY: dict[str, type[SmoothMethod]] = {}
_MODULES = ("mean", "holt", "one_euro", "butterworth", "savgol")
_LOADED = False


def register(cls: type[SmoothMethod]) -> type[SmoothMethod]:
    if not cls.name:
        raise TypeError(f"{cls.__name__} has no 'name'")
    _REGISTRY[cls.name] = cls
    return cls


def _load() -> None:
    global _LOADED
    if _LOADED:
        return
    for mod in _MODULES:
        try:
            import_module(f".{mod}", __name__)
        except ModuleNotFoundError as e:
            if e.name != f"{__name__}.{mod}":
                raise
    _LOADED = True


def methods() -> dict[str, type[SmoothMethod]]:
    _load()
    return dict(_REGISTRY)


def get_method(method: str | SmoothMethod, /, **params: Any) -> SmoothMethod:
    if isinstance(method, SmoothMethod):
        return method
    _load()
    if method not in _REGISTRY:
        raise ParameterError(
            f"The 'method' parameter of smooth must be one of {sorted(_REGISTRY)}. Got {method!r} instead."
        )
    cls = _REGISTRY[method]
    unknown = set(params) - set(cls.param_names())
    if unknown:
        raise ParameterError(
            f"Smoothing method {method!r} has no parameter(s) {sorted(unknown)}; "
            f"its parameters are {list(cls.param_names())}."
        )
    return cls(**params)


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
