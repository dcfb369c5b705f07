"""Tracker skeletons as plain data, one module per tracker.

>>> from skelfix import skeletons
>>> skeletons.get("azure_kinect").n_joints
32
>>> sorted(skeletons.names())
['azure_kinect', 'kinect_v1', 'kinect_v2']
"""

from __future__ import annotations

from importlib import import_module

from .._errors import ParameterError
from ..skeleton import Skeleton

__all__ = ["get", "names"]

_MODULES = {
    "azure_kinect": "azure_kinect",
    "kinect_v2": "kinect_v2",
    "kinect_v1": "kinect_v1",
}
_ALIASES = {"orbbec_femto": "azure_kinect", "k4abt": "azure_kinect", "femto": "azure_kinect"}


def names() -> list[str]:
    """Names accepted by :func:`get` (aliases excluded)."""
    return list(_MODULES)


def get(name: str) -> Skeleton:
    """The tracker skeleton called ``name`` (``"azure_kinect"``, ``"kinect_v2"``, ``"kinect_v1"``).

    ``"orbbec_femto"`` is an alias of ``"azure_kinect"``: the Femto runs the same body-tracking SDK.
    """
    key = _ALIASES.get(name, name)
    if key not in _MODULES:
        raise ParameterError(
            f"The 'name' parameter of skeletons.get must be one of {sorted(_MODULES)}. "
            f"Got {name!r} instead."
        )
    return import_module(f".{_MODULES[key]}", __name__).SKELETON
